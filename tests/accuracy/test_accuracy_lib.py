#!/usr/bin/python3
"""The analysis of bench/accuracy on synthetic data whose answers are known by construction
(ctest label `unit`). Usage: test_accuracy_lib.py BENCH_ACCURACY_DIR"""
import math
import sys
import unittest

import numpy as np

sys.path.insert(0, sys.argv.pop(1) if len(sys.argv) > 1 else "bench/accuracy")
import accuracy_lib as lib  # noqa: E402


class ParetoFront(unittest.TestCase):
    def test_textbook_front(self):
        # (cost, error): 0, 1 and 3 trade cost for error; 2 is beaten by 1 on both; 4 by 3.
        costs = [1.0, 2.0, 3.0, 4.0, 5.0]
        errors = [5.0, 2.0, 3.0, 1.0, 1.5]
        self.assertEqual(lib.pareto_front(costs, errors), [0, 1, 3])

    def test_equal_error_keeps_only_the_cheapest(self):
        # Three settings all within the noise (score 1): the cheapest dominates the others.
        self.assertEqual(lib.pareto_front([3.0, 1.0, 2.0], [1.0, 1.0, 1.0]), [1])

    def test_exact_ties_are_all_kept(self):
        self.assertEqual(lib.pareto_front([1.0, 1.0, 2.0], [2.0, 2.0, 1.0]), [0, 1, 2])

    def test_nan_is_never_optimal(self):
        self.assertEqual(lib.pareto_front([1.0, 2.0], [math.nan, 3.0]), [1])

    def test_brute_force_agrees_on_random_clouds(self):
        rng = np.random.default_rng(5)
        for _ in range(50):
            c, e = rng.random(12), rng.random(12)
            want = [i for i in range(12)
                    if not any(c[j] <= c[i] and e[j] <= e[i] and (c[j] < c[i] or e[j] < e[i])
                               for j in range(12))]
            self.assertEqual(lib.pareto_front(list(c), list(e)), want)


class Noise(unittest.TestCase):
    def test_pairwise_rms_of_gaussian_members_is_sqrt2_sigma(self):
        # Independent members with standard deviation sigma: E[(a - b)^2] = 2 sigma^2.
        rng = np.random.default_rng(1)
        sigma = 0.03
        members = list(1.0 + sigma * rng.standard_normal(400))
        rms = lib.pairwise_rms(members, lambda a, b: abs(a - b))
        self.assertAlmostEqual(rms / (math.sqrt(2) * sigma), 1.0, delta=0.1)

    def test_pairwise_rms_needs_two_members(self):
        self.assertTrue(math.isnan(lib.pairwise_rms([1.0], lambda a, b: abs(a - b))))

    def test_classification_at_the_threshold(self):
        self.assertEqual(lib.classify(0.29, 0.1), "noise")
        self.assertEqual(lib.classify(0.31, 0.1), "error")
        self.assertEqual(lib.classify(-0.31, 0.1), "error")
        self.assertEqual(lib.classify(math.nan, 0.1), "?")
        self.assertEqual(lib.classify(0.1, math.nan), "?")

    def test_false_alarm_rate_of_pure_noise_is_small(self):
        # Members and a "setting" that differ only by noise: the error against a reference is
        # a difference of two runs, like the pairwise distance, so 3 noise levels are 3
        # standard deviations of it: 0.27 % false alarms.
        rng = np.random.default_rng(2)
        sigma = 1.0
        alarms = 0
        trials = 4000
        noise = math.sqrt(2) * sigma
        for _ in range(trials):
            alarms += lib.classify(rng.normal(0, sigma) - rng.normal(0, sigma), noise) == "error"
        self.assertLess(alarms / trials, 0.015)

    def test_a_known_offset_is_found(self):
        # An offset of 8 sigma on top of the same noise (threshold 3 sqrt(2) = 4.24 sigma,
        # 2.7 standard deviations below the offset) is called an error 99.6 % of the time, and
        # its systematic part is recovered from error and noise.
        rng = np.random.default_rng(3)
        noise = math.sqrt(2)
        hits = sum(lib.classify(8 + rng.normal(0, 1) - rng.normal(0, 1), noise) == "error"
                   for _ in range(1000))
        self.assertGreater(hits, 985)
        self.assertAlmostEqual(lib.systematic(5.0, 3.0), 4.0)
        self.assertEqual(lib.systematic(1.0, 3.0), 0.0)

    def test_score_floors_at_one_and_takes_the_worst_metric(self):
        self.assertEqual(lib.score([0.1, 0.1], [0.1, 0.1]), 1.0)
        self.assertAlmostEqual(lib.score([0.9, 0.1], [0.1, 0.1]), 3.0)
        self.assertAlmostEqual(lib.score([0.1, 1.2], [0.1, 0.1]), 4.0)

    def test_largest_accurate_dt_stops_at_the_first_failure(self):
        dts = [1, 2, 3, 4, 5]
        self.assertEqual(lib.largest_accurate(dts, [1, 1, 1, 2, 3]), 3)
        # 4 passes only by luck above the failing 3: not recommended.
        self.assertEqual(lib.largest_accurate(dts, [1, 1, 2, 1, 3]), 2)
        self.assertIsNone(lib.largest_accurate(dts, [2, 1, 1, 1, 1]))


class CapturedFraction(unittest.TestCase):
    def test_against_a_numerical_average(self):
        tau, t1, t2 = 50.0, 8.0, 20.0
        t = np.linspace(t1, t2, 200001)
        want = np.trapz(1 - np.exp(-t / tau), t) / (t2 - t1)
        self.assertAlmostEqual(lib.captured_fraction(tau, t1, t2), want, places=9)

    def test_limits(self):
        # A fast relaxation shows all of the change; a slow one about (t1 + t2) / (2 tau).
        self.assertAlmostEqual(lib.captured_fraction(1e-3, 8, 20), 1.0, places=9)
        self.assertAlmostEqual(lib.captured_fraction(1e6, 8, 20), 14 / 1e6, places=9)
        self.assertTrue(math.isnan(lib.captured_fraction(math.nan, 8, 20)))


class ProfileNorms(unittest.TestCase):
    def test_phi_l2_of_a_scaled_profile(self):
        # phi = (1 + a) phi_ref: the relative L2 distance is a, whatever the shape and dz.
        z = np.arange(0.25, 10, 0.5)
        ref = 0.6 * np.exp(-((z - 2) / 2) ** 2)
        self.assertAlmostEqual(lib.phi_l2(1.05 * ref, ref, 0.5), 0.05, places=12)

    def test_phi_l2_pads_the_shorter_profile_with_empty_bins(self):
        # A run whose grains flew one bin higher: the reference's missing bin counts as phi = 0.
        self.assertAlmostEqual(lib.phi_l2([0.5, 0.5, 0.1], [0.5, 0.5], 1.0),
                               0.1 / math.sqrt(0.5), places=12)

    def test_vx_l2_ignores_empty_bins_and_weights_by_phi(self):
        # A wild velocity in a bin the reference never filled (phi = 0, v NaN) must not count;
        # a uniform offset of 10 % gives 0.1 whatever the weights.
        ref_v = np.array([1.0, 2.0, 3.0, np.nan])
        ref_phi = np.array([0.6, 0.5, 0.1, 0.0])
        v = np.array([1.1, 2.2, 3.3, 50.0])
        self.assertAlmostEqual(lib.vx_l2(v, ref_v, ref_phi, 0.5), 0.1, places=12)


if __name__ == "__main__":
    unittest.main()
