// remarl/envs/mujoco/mujoco_model.hpp — RAII handles of MuJoCo objects and in-memory model loading.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_MUJOCO_MUJOCO_MODEL_HPP
#define REMARL_ENVS_MUJOCO_MUJOCO_MODEL_HPP

/// @file
/// The one header of remarl that includes `<mujoco/mujoco.h>` (Debian's libmujoco-dev 2.2.2, or a
/// later MuJoCo); every other MuJoCo header of `remarl/envs/mujoco/` includes this one. Users
/// include the umbrella `remarl/mujoco.hpp` and link `remarl::mujoco` (CMake).

#include <mujoco/mujoco.h>

#include <cstring>
#include <memory>
#include <string>
#include <string_view>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::envs::mujoco {

/// Deleters so that `std::unique_ptr` owns MuJoCo objects.
struct ModelDeleter {
  void operator()(mjModel* m) const noexcept { mj_deleteModel(m); }
};
struct DataDeleter {
  void operator()(mjData* d) const noexcept { mj_deleteData(d); }
};
/// Owning handles of an mjModel (shared read-only by every copy) and of one copy's mjData.
using ModelPtr = std::unique_ptr<mjModel, ModelDeleter>;
using DataPtr = std::unique_ptr<mjData, DataDeleter>;

/// MuJoCo's library version (e.g. 222 for 2.2.2).
[[nodiscard]] inline int library_version() noexcept { return mj_version(); }

/// Compiles an MJCF document held in memory, without touching the file system.
///
/// MuJoCo 2.2.2 has no buffer API: its `mjVFS` is a public struct of fixed arrays (about 2 MB,
/// so it is heap-allocated here, never put on a thread's stack), filled with
/// `mj_makeEmptyFileVFS` + `mj_findFileVFS` + memcpy. MuJoCo >= 3 made `mjVFS` opaque and
/// offers `mj_addBufferVFS`; this helper is the one place that knows the difference.
/// @param xml   the MJCF text
/// @param name  the virtual file name (appears in MuJoCo's error messages)
/// @throws remarl::Error with MuJoCo's compiler message when the model does not compile
[[nodiscard]] inline ModelPtr load_model(std::string_view xml, const std::string& name = "model.xml") {
  REMARL_CHECK(!xml.empty(), "remarl::mujoco::load_model: empty MJCF text for '", name, "'");
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
#if defined(mjVERSION_HEADER) && mjVERSION_HEADER >= 300
  const int added = mj_addBufferVFS(vfs.get(), name.c_str(), xml.data(), static_cast<int>(xml.size()));
  REMARL_CHECK(added == 0, "remarl::mujoco::load_model: mj_addBufferVFS failed (", added, ") for '", name, "'");
#else
  const int made = mj_makeEmptyFileVFS(vfs.get(), name.c_str(), static_cast<int>(xml.size()));
  REMARL_CHECK(made == 0, "remarl::mujoco::load_model: mj_makeEmptyFileVFS failed (", made, " vs 0) for '",
               name, "'");
  const int idx = mj_findFileVFS(vfs.get(), name.c_str());
  REMARL_CHECK(idx >= 0, "remarl::mujoco::load_model: '", name, "' not found in the VFS just filled");
  std::memcpy(vfs->filedata[idx], xml.data(), xml.size());
#endif
  char error[1000] = "";
  mjModel* model = mj_loadXML(name.c_str(), vfs.get(), error, static_cast<int>(sizeof error));
  mj_deleteVFS(vfs.get());
  REMARL_CHECK(model != nullptr, "remarl::mujoco::load_model: MuJoCo ", mj_versionString(),
               " could not compile '", name, "': ", error);
  return ModelPtr(model);
}

/// A fresh mjData for `model` (its stack is sized by the model's `<size nstack>`).
[[nodiscard]] inline DataPtr make_data(const mjModel* model) {
  mjData* d = mj_makeData(model);
  REMARL_CHECK(d != nullptr, "remarl::mujoco::make_data: mj_makeData returned null (out of memory?)");
  return DataPtr(d);
}

/// Id of the named object of `type` (mjOBJ_JOINT, mjOBJ_ACTUATOR, mjOBJ_BODY, ...).
/// @throws remarl::Error naming the object when the model has no such object
[[nodiscard]] inline int id_of(const mjModel* model, int type, const std::string& name, std::string_view where) {
  const int id = mj_name2id(model, type, name.c_str());
  REMARL_CHECK(id >= 0, where, ": the model has no ", type == mjOBJ_JOINT ? "joint" : type == mjOBJ_ACTUATOR ? "actuator" : "body",
               " named '", name, "'. Check the task's partition against the MJCF");
  return id;
}

}  // namespace remarl::envs::mujoco

#endif  // REMARL_ENVS_MUJOCO_MUJOCO_MODEL_HPP
