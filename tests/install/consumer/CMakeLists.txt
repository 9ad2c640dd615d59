# A project outside the tree that uses the installed toonfem (tests/install/test_install.sh).
#   EXPECT_IO OFF: find_package(toonfem COMPONENTS core) must not load toonfem::io;
#   EXPECT_IO ON:  find_package(toonfem) without components loads it (its dependencies are there).
cmake_minimum_required(VERSION 3.25)
project(toonfem_consumer LANGUAGES CXX)
option(EXPECT_IO "" OFF)
if(EXPECT_IO)
  find_package(toonfem 0.1 REQUIRED)
  if(NOT TARGET toonfem::io)
    message(FATAL_ERROR "find_package(toonfem) without components did not load toonfem::io")
  endif()
else()
  find_package(toonfem 0.1 REQUIRED COMPONENTS core)
  if(TARGET toonfem::io)
    message(FATAL_ERROR "toonfem::io was loaded for a core-only consumer")
  endif()
endif()
add_executable(consumer ${TOONFEM_EXAMPLE})
target_link_libraries(consumer PRIVATE toonfem::core)
