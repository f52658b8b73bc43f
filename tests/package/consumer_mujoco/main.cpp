// A user's program taking in the optional MuJoCo component: find_package(remarl COMPONENTS mujoco).
#include <mujoco/mujoco.h>

#include <cstdio>
#include <remarl/remarl.hpp>

int main() {
  std::printf("remarl %s with MuJoCo %d\n", remarl::kVersion, mj_version());
  return mj_version() >= 222 ? 0 : 1;
}
