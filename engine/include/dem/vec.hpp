#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>  // cross(): declared in Core, defined in Geometry

namespace dem {
using Vec3 = Eigen::Vector3d;
}
