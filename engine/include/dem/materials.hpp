// Contact parameters of a pair of materials, and their conversion from the forms a user gives.
#pragma once

#include <cmath>
#include <numbers>

namespace dem {

enum class TangentialLaw {
  kHistory,  // spring-dashpot with history, capped by Coulomb (physics.md, the default)
  kViscous,  // F_t = -min(gamma_t |v_t|, mu |F_n|) v_t/|v_t|, no history
};

// The coefficients of the contact law for one contact, in absolute units.
struct PairCoefficients {
  double k_n = 0;      // normal stiffness, mg/D
  double gamma_n = 0;  // normal damping, force per normal velocity, m sqrt(g/D)
  double k_t = 0;      // tangential stiffness, mg/D
  double gamma_t = 0;  // tangential damping, force per tangential velocity, m sqrt(g/D)
  double mu = 0;       // Coulomb friction coefficient
};

// A material pair as the engine keeps it. The damping coefficients depend on the effective
// mass of the contact as gamma = coefficient * m_eff^damping_mass_exponent: the restitution
// form keeps e_n and e_t the same for any pair of grains (exponent 1/2), LAMMPS'
// gran/hooke/history takes gamma per unit effective mass (exponent 1). For monodisperse grains
// m_eff is one number per pair type and the coefficients are resolved once.
struct MaterialPair {
  double k_n = 0;                     // mg/D
  double k_t = 0;                     // mg/D
  double mu = 0;
  double gamma_n_coefficient = 0;     // gamma_n = this * m_eff^exponent
  double gamma_t_coefficient = 0;     // gamma_t = this * m_eff^exponent
  double damping_mass_exponent = 0.5;
  TangentialLaw tangential = TangentialLaw::kHistory;
  bool clip_attractive_normal = false;  // choice: off, as LAMMPS and LIGGGHTS by default

  PairCoefficients resolve(double effective_mass) const {
    const double scale = damping_mass_exponent == 1.0 ? effective_mass
                         : damping_mass_exponent == 0.5 ? std::sqrt(effective_mass)
                                                        : std::pow(effective_mass, damping_mass_exponent);
    return {k_n, gamma_n_coefficient * scale, k_t, gamma_t_coefficient * scale, mu};
  }
  bool has_friction() const { return mu > 0; }
};

// zeta = -ln e / sqrt(pi^2 + ln^2 e): damping ratio of a linear spring-dashpot with restitution e.
inline double damping_ratio(double restitution) {
  const double l = std::log(restitution);
  return -l / std::sqrt(std::numbers::pi * std::numbers::pi + l * l);
}

// Duration of a head-on contact of the linear spring-dashpot, sqrt(D/g).
inline double collision_time(double k_n, double effective_mass, double e_n) {
  const double l = std::log(e_n);
  return std::sqrt(effective_mass * (std::numbers::pi * std::numbers::pi + l * l) / k_n);
}

// Restitution form of physics.md: gamma_n = 2 zeta_n sqrt(k_n m_eff);
// k_t = (2/7) k_n (pi^2 + ln^2 e_t) / (pi^2 + ln^2 e_n) and gamma_t = -(4/7) m_eff ln(e_t) / t_c,
// so that a sticking contact oscillates tangentially with the same t_c and restitution e_t
// (a sphere's tangential effective mass is (2/7) m_eff).
inline MaterialPair restitution_form(double e_n, double e_t, double mu, double k_n,
                                     TangentialLaw law = TangentialLaw::kHistory) {
  constexpr double pi2 = std::numbers::pi * std::numbers::pi;
  const double ln_n = std::log(e_n), ln_t = std::log(e_t);
  MaterialPair m;
  m.k_n = k_n;
  m.k_t = (2.0 / 7.0) * k_n * (pi2 + ln_t * ln_t) / (pi2 + ln_n * ln_n);
  m.mu = mu;
  m.gamma_n_coefficient = 2.0 * damping_ratio(e_n) * std::sqrt(k_n);
  // t_c = sqrt(m_eff) * sqrt((pi^2 + ln^2 e_n)/k_n), so gamma_t also scales as sqrt(m_eff).
  m.gamma_t_coefficient = -(4.0 / 7.0) * ln_t / std::sqrt((pi2 + ln_n * ln_n) / k_n);
  m.damping_mass_exponent = 0.5;
  m.tangential = law;
  return m;
}

// Explicit form, as LAMMPS' pair gran/hooke/history and fix wall/gran take it:
// F_n = k_n delta - m_eff gamma_n v_n, F_t = -(k_t xi + m_eff gamma_t v_t): gamma per unit mass.
inline MaterialPair explicit_form(double k_n, double gamma_n, double k_t, double gamma_t,
                                  double mu, TangentialLaw law = TangentialLaw::kHistory) {
  MaterialPair m;
  m.k_n = k_n;
  m.k_t = k_t;
  m.mu = mu;
  m.gamma_n_coefficient = gamma_n;
  m.gamma_t_coefficient = gamma_t;
  m.damping_mass_exponent = 1.0;
  m.tangential = law;
  return m;
}

// The study's materials (physics.md).
inline MaterialPair study_grain_grain() { return restitution_form(0.972, 0.25, 0.33, 2e5); }
inline MaterialPair study_grain_wall() { return restitution_form(0.8, 0.35, 0.596, 2e5); }

}  // namespace dem
