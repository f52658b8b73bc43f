// expect: static assertion failed: remarl::compiled was built for the ABI namespace isa_[a-z0-9_]+, but this translation unit compiles remarl into isa_compile_fail_case \(other instruction-set flags
// Compiled mode (remarl::compiled) from a translation unit whose ABI namespace is not the
// library's, as one compiled with other -m flags would be (pinned here to a name no build has):
// the first error names both namespaces and the fix (core/abi.hpp), instead of a link error.
// Registered with the build's remarl/compiled_abi.hpp on the include path (../CMakeLists.txt).
#define REMARL_COMPILED 1
#define REMARL_ABI_NAMESPACE isa_compile_fail_case
#include "remarl/core/abi.hpp"  // what every remarl header includes first (the cheapest to compile)
