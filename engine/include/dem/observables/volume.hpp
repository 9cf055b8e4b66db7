// The part of a sphere's volume inside a bin, for volume fractions (docs/result-file.md).
#pragma once

namespace dem::observables {

// Volume of the sphere of centre height zc and radius r between the planes z = z0 and
// z = z1 (z0 <= z1), exactly, by the spherical cap formula: the part of the sphere below a
// plane at height h above its lowest point (0 <= h <= 2r) is the cap V(h) = pi h^2 (3r - h) / 3,
// and the slab is V(z1 - (zc - r)) - V(z0 - (zc - r)) with h clamped to [0, 2r].
double sphere_slab_volume(double zc, double r, double z0, double z1);

// Volume of the sphere of centre (yc, zc) (any x) and radius r inside the infinite prism
// y0 <= y <= y1, z0 <= z <= z1 (along x). The section of the sphere at height z is a disc of
// radius a(z) = sqrt(r^2 - (z - zc)^2), whose area within the y strip is exact (circular
// segments); that area is integrated over z by Gauss-Legendre quadrature on pieces split at
// the heights where the disc's edge meets y0 or y1, so the integrand is smooth on each piece.
// Exact when the strip holds the whole disc; else within about 3e-5 of a fine-grid integration
// (tests/engine/unit_observables_test.cpp), and the pieces of a sphere sum to its volume.
double sphere_prism_volume(double yc, double zc, double r, double y0, double y1, double z0,
                           double z1);

// Area of the disc of radius a centred at 0 within the strip u0 <= u <= u1 (exact).
double disc_strip_area(double a, double u0, double u1);

}  // namespace dem::observables
