#include "dem/observables/steady_state.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

#include "saved_state.hpp"

namespace dem::observables {

SteadyStateDetector::SteadyStateDetector(const SteadyCriterion& criterion, double ke_floor)
    : c_(criterion),
      ke_floor_(ke_floor),
      dv_(std::numeric_limits<double>::quiet_NaN()),
      dke_(std::numeric_limits<double>::quiet_NaN()) {}

bool SteadyStateDetector::add(double t, double v, double ke) {
  if (!started_) {
    started_ = true;
    t0_ = t;
  }
  const long w = static_cast<long>(std::floor((t - t0_) / c_.window + 1e-9));
  bool fired = false;
  if (w != window_ && count_ > 0) {
    // Window window_ is complete.
    const double mv = sum_v_ / static_cast<double>(count_);
    const double mke = sum_ke_ / static_cast<double>(count_);
    if (have_previous_) {
      dv_ = std::abs(mv - prev_v_) / std::max(std::abs(mv), c_.velocity_floor);
      dke_ = std::abs(mke - prev_ke_) / std::max(std::abs(mke), ke_floor_);
      const bool pass = dv_ <= c_.tolerance && dke_ <= c_.tolerance;
      passes_ = pass ? passes_ + 1 : 0;
      if (!steady_ && passes_ >= std::max(1u, c_.windows)) {
        steady_ = true;
        t_steady_ = t;
        fired = true;
      }
    }
    prev_v_ = mv;
    prev_ke_ = mke;
    have_previous_ = true;
    sum_v_ = sum_ke_ = 0;
    count_ = 0;
  }
  window_ = w;
  sum_v_ += v;
  sum_ke_ += ke;
  ++count_;
  return fired;
}

void SteadyStateDetector::save_state(ObserverData& out, const std::string& name) const {
  out[name] = {ke_floor_,
               started_ ? 1.0 : 0.0,
               steady_ ? 1.0 : 0.0,
               have_previous_ ? 1.0 : 0.0,
               t0_,
               t_steady_,
               static_cast<double>(window_),
               sum_v_,
               sum_ke_,
               detail::encode_count(count_),
               prev_v_,
               prev_ke_,
               detail::encode_count(passes_),
               dv_,
               dke_};
}

void SteadyStateDetector::restore_state(const ObserverData& in, const std::string& name) {
  detail::SavedArray a(in, name);
  ke_floor_ = a.real();
  started_ = a.flag();
  steady_ = a.flag();
  have_previous_ = a.flag();
  t0_ = a.real();
  t_steady_ = a.real();
  window_ = a.integer();
  sum_v_ = a.real();
  sum_ke_ = a.real();
  count_ = static_cast<std::size_t>(a.count());
  prev_v_ = a.real();
  prev_ke_ = a.real();
  passes_ = static_cast<unsigned>(a.count());
  dv_ = a.real();
  dke_ = a.real();
  a.done();
}

double block_standard_error(std::span<const double> x, std::size_t* block) {
  constexpr std::size_t kMinBlocks = 16;
  const std::size_t n = x.size();
  if (block) *block = 1;
  if (n < 2) return 0;
  std::vector<double> y(x.begin(), x.end());
  const auto se_of = [](const std::vector<double>& v) {
    const double m = static_cast<double>(v.size());
    double mean = 0;
    for (double a : v) mean += a;
    mean /= m;
    double ss = 0;
    for (double a : v) ss += (a - mean) * (a - mean);
    return std::sqrt(ss / (m - 1) / m);
  };
  std::vector<double> se;
  std::vector<std::size_t> sizes, blocks;
  std::size_t b = 1;
  while (y.size() >= kMinBlocks || se.empty()) {
    se.push_back(se_of(y));
    sizes.push_back(b);
    blocks.push_back(y.size());
    std::vector<double> next(y.size() / 2);
    for (std::size_t i = 0; i < next.size(); ++i) next[i] = 0.5 * (y[2 * i] + y[2 * i + 1]);
    y.swap(next);
    b *= 2;
    if (y.size() < 2) break;
  }
  for (std::size_t k = 0; k + 1 < se.size(); ++k) {
    const double err = se[k] / std::sqrt(2.0 * (static_cast<double>(blocks[k]) - 1));
    if (se[k + 1] <= se[k] + err) {
      if (block) *block = sizes[k + 1];
      return se[k + 1];
    }
  }
  const auto it = std::max_element(se.begin(), se.end());
  if (block) *block = sizes[static_cast<std::size_t>(it - se.begin())];
  return *it;
}

SeriesStats series_stats(std::span<const double> x) {
  SeriesStats s;
  s.n = x.size();
  if (s.n == 0) return s;
  for (double a : x) s.mean += a;
  s.mean /= static_cast<double>(s.n);
  if (s.n > 1) {
    double ss = 0;
    for (double a : x) ss += (a - s.mean) * (a - s.mean);
    s.std = std::sqrt(ss / static_cast<double>(s.n - 1));
  }
  s.stderr_mean = block_standard_error(x, &s.block);
  return s;
}

SaturationFit fit_saturation(std::span<const double> t, std::span<const double> v) {
  SaturationFit fit;
  const std::size_t n = std::min(t.size(), v.size());
  fit.points = n;
  if (n < 3) return fit;
  // Start: V_L from the last quarter, tau where V first reaches (1 - 1/e) V_L.
  double vl = 0;
  const std::size_t tail = n - n / 4;
  for (std::size_t i = tail; i < n; ++i) vl += v[i];
  vl /= static_cast<double>(n - tail);
  double tau = 0.25 * (t[n - 1] - t[0]);
  for (std::size_t i = 0; i < n; ++i)
    if ((vl > 0 && v[i] >= (1 - std::exp(-1.0)) * vl) ||
        (vl < 0 && v[i] <= (1 - std::exp(-1.0)) * vl)) {
      tau = std::max(t[i], 1e-3 * (t[n - 1] - t[0]) + 1e-12);
      break;
    }
  Eigen::Vector2d p(vl, std::log(std::max(tau, 1e-12)));
  const auto residuals = [&](const Eigen::Vector2d& q, Eigen::VectorXd& r, Eigen::MatrixXd* jac) {
    const double a = q[0], ta = std::exp(q[1]);
    r.resize(static_cast<Eigen::Index>(n));
    if (jac) jac->resize(static_cast<Eigen::Index>(n), 2);
    for (std::size_t i = 0; i < n; ++i) {
      const double e = std::exp(-t[i] / ta);
      const auto k = static_cast<Eigen::Index>(i);
      r[k] = a * (1 - e) - v[i];
      if (jac) {
        (*jac)(k, 0) = 1 - e;
        (*jac)(k, 1) = -a * e * t[i] / ta;  // d/d(ln tau) = tau d/dtau
      }
    }
    return r.squaredNorm();
  };
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  double cost = residuals(p, r, &J);
  double lambda = 1e-3;
  unsigned it = 0;
  for (; it < 200; ++it) {
    const Eigen::Matrix2d A = J.transpose() * J;
    const Eigen::Vector2d g = J.transpose() * r;
    Eigen::Matrix2d damped = A;
    damped.diagonal() += lambda * A.diagonal().cwiseMax(1e-12);
    const Eigen::Vector2d step = damped.ldlt().solve(-g);
    const Eigen::Vector2d trial = p + step;
    Eigen::VectorXd rt;
    const double trial_cost = residuals(trial, rt, nullptr);
    if (std::isfinite(trial_cost) && trial_cost < cost) {
      const double gain = cost - trial_cost;
      p = trial;
      cost = residuals(p, r, &J);
      lambda = std::max(lambda / 3, 1e-12);
      if (gain <= 1e-14 * cost && step.norm() <= 1e-10 * (1 + p.norm())) break;
    } else {
      lambda *= 4;
      if (lambda > 1e12) break;
    }
  }
  fit.iterations = it;
  fit.v_limit = p[0];
  fit.tau = std::exp(p[1]);
  const double dof = static_cast<double>(n) - 2;
  const double s2 = cost / dof;
  fit.rms_residual = std::sqrt(cost / static_cast<double>(n));
  const Eigen::Matrix2d cov = s2 * (J.transpose() * J).inverse();
  fit.v_limit_error = std::sqrt(std::max(0.0, cov(0, 0)));
  fit.tau_error = fit.tau * std::sqrt(std::max(0.0, cov(1, 1)));
  fit.ok = std::isfinite(fit.v_limit) && std::isfinite(fit.tau) && fit.tau > 0 &&
           std::isfinite(fit.v_limit_error) && std::isfinite(fit.tau_error);
  return fit;
}

}  // namespace dem::observables
