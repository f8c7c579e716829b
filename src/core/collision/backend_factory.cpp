#include <stdexcept>

#include "multi_arm_planner/collision/collision_backend.h"

namespace multi_arm_planner::core {

std::unique_ptr<CollisionBackend> makeBackend(const std::string& name) {
  if (name == "fcl") return makeFclBackend();
  if (name == "bullet") return makeBulletBackend();
  throw std::invalid_argument("unknown collision backend '" + name + "' (expected fcl or bullet)");
}

}  // namespace multi_arm_planner::core
