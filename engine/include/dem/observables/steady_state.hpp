// Steady state of a run and its limit velocity V_L (physics.md, "What a run measures").
//
// Criterion (SteadyStateDetector): the series of samples is cut into consecutive windows of
// length T_w (SteadyCriterion::window, from t = the first sample); when a window is complete,
// its means of V (mean velocity x) and of the kinetic energy KE are compared with those of the
// window before. The pair passes if both relative changes are at most `tolerance`:
//   |<V>_k - <V>_(k-1)| <= tol * max(|<V>_k|, v_floor)
//   |<KE>_k - <KE>_(k-1)| <= tol * max(<KE>_k, (1/2) M v_floor^2)     (M: total mass)
// The run is stationary at the end of the `windows`-th consecutive pass; t_steady is that
// time, and the stationary (averaging) window starts there. Why this test rather than a
// statistical trend test: window means of a few tens of time units average the fluctuations
// (thousands of samples, many correlation times), so a relative tolerance is a statement
// about the physics (V_L to about 1 %) that does not depend on the sampling interval nor on
// the autocorrelation of the series, which a t-test on a slope would have to model; requiring
// k consecutive passes guards against a transient that happens to pause. Its bias: an
// exponential approach V_L (1 - exp(-t/tau)) passes once T_w/tau exp(-t/tau) <~ tol, when V is
// within about tol * tau / T_w of V_L; averaging over the following window makes that smaller.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "dem/checkpoint.hpp"
#include "dem/observables/config.hpp"

namespace dem::observables {

class SteadyStateDetector {
 public:
  // ke_floor: the KE below which the relative test uses this value, mgD ((1/2) M v_floor^2).
  SteadyStateDetector(const SteadyCriterion& criterion, double ke_floor);

  // Adds a sample. Returns true at the sample where the criterion first holds.
  bool add(double t, double v, double ke);

  bool steady() const { return steady_; }
  double t_steady() const { return t_steady_; }
  unsigned passes() const { return passes_; }  // consecutive passes so far
  // Window means of the last two complete windows, and their relative changes (NaN before).
  double last_velocity_change() const { return dv_; }
  double last_energy_change() const { return dke_; }

  // The running state (window sums, the previous window's means, passes, t_steady, the KE
  // floor), as the array `name` of `out`, for a checkpoint; restore_state puts it back (the
  // criterion is the constructor's). Throws std::invalid_argument if `in` does not hold it.
  void save_state(ObserverData& out, const std::string& name) const;
  void restore_state(const ObserverData& in, const std::string& name);

 private:
  SteadyCriterion c_;
  double ke_floor_;
  bool started_ = false, steady_ = false, have_previous_ = false;
  double t0_ = 0, t_steady_ = 0;
  long window_ = 0;
  double sum_v_ = 0, sum_ke_ = 0;
  std::size_t count_ = 0;
  double prev_v_ = 0, prev_ke_ = 0;
  unsigned passes_ = 0;
  double dv_, dke_;
};

// Mean, standard deviation (of the fluctuations, 1/(n-1)) and standard error of the mean of a
// series; stderr accounts for autocorrelation by block averaging (block_standard_error).
struct SeriesStats {
  std::size_t n = 0;
  double mean = 0, std = 0, stderr_mean = 0;
  std::size_t block = 0;  // samples per block at which block_standard_error settled
};
SeriesStats series_stats(std::span<const double> x);

// Standard error of the mean of a correlated series by block averaging (Flyvbjerg and
// Petersen 1989): the series is averaged in blocks of 1, 2, 4, ... samples; the standard error
// of the mean of M blocks, s_b / sqrt(M), grows with the block size b until blocks are longer
// than the correlation time, then stays flat. The estimate is the first level whose next level
// is within the statistical error of this one, se_b / sqrt(2 (M - 1)) (the value of the next
// level is returned); levels with fewer than 16 blocks are not used, and if none settles the
// largest estimate is returned. For independent samples it is the usual std / sqrt(n). `block`
// receives the block size used.
double block_standard_error(std::span<const double> x, std::size_t* block = nullptr);

// Least-squares fit of V(t) = V_L (1 - exp(-t / tau)) by Levenberg-Marquardt (Eigen), with
// parameters (V_L, ln tau) so that tau stays positive. Uncertainties from the covariance
// s^2 (J^T J)^-1 at the optimum, s^2 = RSS / (n - 2): exact for independent noise, too small
// for autocorrelated residuals (the fluctuations of V are correlated over a few time units;
// the block error of the stationary mean is the honest error bar of V_L).
struct SaturationFit {
  bool ok = false;  // converged to finite values with tau > 0
  double v_limit = 0, v_limit_error = 0;
  double tau = 0, tau_error = 0;
  double rms_residual = 0;
  std::size_t points = 0;
  unsigned iterations = 0;
};
SaturationFit fit_saturation(std::span<const double> t, std::span<const double> v);

}  // namespace dem::observables
