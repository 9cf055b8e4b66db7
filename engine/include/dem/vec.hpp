#pragma once

#include <Eigen/Core>

namespace dem {
using Vec3 = Eigen::Vector3d;
}
