#pragma once
// Owning handles of MuJoCo's C objects (the RAII habit of storage/h5.hpp): a model and its data
// are deleted with MuJoCo's own functions, on every path.
#include <mujoco/mujoco.h>

#include <memory>

namespace pkmx::sim {

struct ModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using ModelPtr = std::unique_ptr<mjModel, ModelDeleter>;
using DataPtr = std::unique_ptr<mjData, DataDeleter>;

}  // namespace pkmx::sim
