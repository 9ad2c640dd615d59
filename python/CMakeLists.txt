# The Python package `toonfem` in <build>/python: the compiled module toonfem/_toonfem and
# toonfem/__init__.py. scripts/setup.sh makes `python3 -c "import toonfem"` find it; the tests
# put it first on PYTHONPATH.
pybind11_add_module(toonfem_python MODULE bindings.cpp)
set_target_properties(toonfem_python PROPERTIES OUTPUT_NAME _toonfem
                      LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python/toonfem)
# Static libraries linked into a shared module must be position independent.
set_target_properties(toonfem_core toonfem_io PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_link_libraries(toonfem_python PRIVATE toonfem_core toonfem_io)
target_compile_options(toonfem_python PRIVATE ${TOONFEM_WARNINGS})
configure_file(toonfem/__init__.py ${PROJECT_BINARY_DIR}/python/toonfem/__init__.py COPYONLY)
