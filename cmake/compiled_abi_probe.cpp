// Configure-time probe (cmake/RemarlCompiledAbi.cmake): compiled with remarl::compiled's flags,
// it leaves the ABI namespace's name in the object file between markers.
#include "remarl/core/abi.hpp"
extern const char remarl_compiled_abi_probe[];
const char remarl_compiled_abi_probe[] = "REMARL_ABI_NAME=[" REMARL_ABI_STRINGIZE(REMARL_ABI_NAMESPACE) "]";
