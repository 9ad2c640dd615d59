// The executor moved to toonfem/parallel/executor.hpp (the solvers use it inside a body too);
// this header keeps the old include path working.
#pragma once

#include "toonfem/parallel/executor.hpp"
