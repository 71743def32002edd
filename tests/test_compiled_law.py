"""The SMNNs' compiled law computes their numpy law, and a batch member its single run.

Two controllers with the same options, one built under the compiled kernels (one call per
sample, ``smnn_pin.controllers.compiled_law``) and one under numpy (the reference), are
fed the same states, open loop, so that nothing but their own state carries a difference
from one sample to the next. The states move away from the reference and back, so that
every branch runs: the scaling to the limit, the anti-windup, the width guard, the fallback
entering, driving with its bumpless tracking, and handing back. They are compared at every
sample to a rounding bound (tests/tolerances.py): the network's products sum in another
order than numpy's BLAS, exp() is libm's, the mass matrix is solved by Eigen's LU, not
LAPACK's; over N samples each of some 10 (nv + k) operations these accumulate, amplified
by the mass matrix's conditioning where the bumpless tracking solves with it.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from tolerances import assert_within_rounding

from smnn_pin import kernels
from smnn_pin.controllers import PracticalSMNN, make_controller
from smnn_pin.references import RefSample
from smnn_pin.robot import load_robot

N = 700  # samples at 1 ms: the fallback enters after 0.3 s of saturation
TS = 1e-3

OPTIONS = {
    # the preset on UR5 with a low limit: scaling, fallback, bumpless tracking
    "preset": ("ur5", "smnn:practical", dict(torque_limit=8.0, seed=3)),
    # the preset with a torque rate limit it knows (franka-fci's 1000 N m/s): the slew after the
    # compiled law, its anti-windup in the compiled law's state
    "rate": ("ur5", "smnn:practical", dict(torque_limit=8.0, torque_rate_limit=1000.0, seed=9)),
    # a fixed layer, leaky dead-zone law, one bound, identity map, width guard, no anti-windup
    "fixed": (
        "ur5",
        "smnn:custom",
        dict(
            boundary="fixed",
            phi=0.5,
            eps_law="deadzone",
            sigma=0.5,
            eps_max=40.0,
            eps0=1.0,
            torque_limit=30.0,
            anti_windup=False,
            torque_map="identity",
            s_min=0.9,
            eta=(45.0, 2.0, 1.0, 1.0, 48.0),
            seed=1,
        ),
    ),
    # the paper's relay with per-joint caps, a per-joint fallback threshold, a filter
    "sign": (
        "two_link_wai2003",
        "smnn:custom",
        dict(
            eps_max=[30.0, 60.0],
            eps0=2.0,
            torque_limit=[20.0, 10.0],
            fallback_s=[2.0, 4.0],
            velocity_cutoff=30.0,
            seed=2,
        ),
    ),
    # every option off: the literal law, the class of the literal law, its NN-only ablation
    "literal": ("two_link_wai2003", "smnn:custom", dict(seed=4)),
    "smnn": ("ur5", "smnn", dict(seed=5)),
    "nn": ("two_link_wai2003", "nn", dict(seed=6, eps0=1.5)),
    # the weighted laws (zoo): D S in the laws, eps D^-1/2 sgn(S), eps' = eta5 |D^1/2 S|_1
    "weighted": ("ur5", "smnn:weighted", dict(seed=7)),
    "nn:weighted": ("two_link_wai2003", "nn:weighted", dict(seed=8, weights=[1.0, 0.3])),
}


def _controller(robot_name: str, name: str, options: dict, kernel: str):
    with kernels.use(kernel):
        ctrl = make_controller(name, load_robot(robot_name), **options)
        ctrl.reset()
    return ctrl


def _states(robot, n: int, seed: int):
    """Times, states and references: a slow motion, far from the reference and back."""
    rng = np.random.default_rng(seed)
    nv = robot.nv
    t = np.arange(n) * TS
    t[n // 2] = t[n // 2 - 1]  # one repeated time: a sample the numpy path takes (dt = 0)
    phase = rng.uniform(0, 2 * np.pi, nv)
    qm = 0.3 * np.sin(2 * np.pi * 0.5 * t[:, None] + phase)
    far = np.where((t > 0.05) & (t < 0.45), 1.0, 0.0)[:, None]  # 0.4 s away from the reference
    q = qm + far * rng.uniform(0.3, 0.6, nv) + 1e-3 * rng.normal(size=(n, nv))
    v = np.gradient(q, TS, axis=0) + 1e-2 * rng.normal(size=(n, nv))
    dqm = np.gradient(qm, TS, axis=0)
    ddqm = np.gradient(dqm, TS, axis=0)
    return (
        t,
        q,
        v,
        [RefSample(qm[i : i + 1], qm[i : i + 1], dqm[i : i + 1], ddqm[i : i + 1]) for i in range(n)],
    )


@pytest.mark.parametrize("case", sorted(OPTIONS))
def test_the_compiled_law_is_the_numpy_law(case):
    robot_name, name, options = OPTIONS[case]
    fast, slow = (_controller(robot_name, name, options, k) for k in ("compiled", "numpy"))
    t, q, v, refs = _states(fast.robot, N, seed=len(case))
    nv, k = fast.nv, fast.hidden
    names = tuple(slow.log_shapes())
    cond = 1.0  # the bumpless tracking solves with the mass matrix: its conditioning amplifies
    if getattr(fast, "bumpless", False):
        cond = max(np.linalg.cond(fast.dynamics.mass_matrix(q[i : i + 1])[0]) for i in range(0, N, 50))
    seen = {"fallback": 0, "scaled": 0, "clamped": 0, "compiled": 0, "slewed": 0}
    previous = None
    for i in range(N):
        qi, vi = q[i : i + 1], v[i : i + 1]
        tau_f = fast.compute(t[i], qi, vi, refs[i])
        tau_s = slow.compute(t[i], qi, vi, refs[i])
        seen["compiled"] += fast._fast is not None and not fast._fast.stale
        n_ops = (i + 1) * 10 * (2 * nv + k)  # samples x (the network's and a recursion's operations)
        assert_within_rounding(
            tau_f, tau_s, n=n_ops, scale=np.abs(tau_s).max() + 1.0, cond=cond, what=f"tau {i}"
        )
        logs_f, logs_s = fast.log_values(names), slow.log_values(names)
        assert logs_f.keys() == logs_s.keys()
        for key in names:
            a, b = np.asarray(logs_f[key], dtype=float), np.asarray(logs_s[key], dtype=float)
            assert a.shape == b.shape, key
            assert_within_rounding(a, b, n=n_ops, scale=np.abs(b).max() + 1.0, cond=cond, what=f"{key} {i}")
        for key in ("W", "V", "m", "s", "int_e", "eps"):
            b = getattr(slow, key)
            assert_within_rounding(getattr(fast, key), b, n=n_ops, scale=np.abs(b).max() + 1.0, cond=cond)
        assert np.array_equal(getattr(fast, "frozen_samples", 0), getattr(slow, "frozen_samples", 0))
        assert np.array_equal(fast.s_clamped_total, slow.s_clamped_total)
        seen["fallback"] += int(logs_s.get("fallback", [0])[0])
        seen["scaled"] += bool(logs_s.get("scale", [1])[0] < 1)
        seen["clamped"] += int(logs_s["s_clamped"][0])
        if previous is not None and "torque_rate_limit" in options:  # a step at the limit: slewed
            seen["slewed"] += bool(
                np.any(np.abs(tau_s - previous) >= options["torque_rate_limit"] * TS * (1 - 1e-9))
            )
        previous = tau_s
    assert seen["compiled"] >= N - 2  # all but the first and the repeated sample
    if case == "preset":
        assert seen["fallback"] > 10 and seen["scaled"] > 10  # the branches ran
    if case == "fixed":
        assert seen["scaled"] > 10 and seen["clamped"] > 0
    if case == "rate":  # slewed samples, and adaptation frozen by them (equal counts asserted above)
        assert seen["slewed"] > 10 and int(np.max(slow.frozen_samples)) > 0


class Tweaked(PracticalSMNN):
    """A subclass that redefines a method of the law (here to the same numbers)."""

    def robust_term(self, s_vec: np.ndarray) -> np.ndarray:
        return super().robust_term(s_vec)


def test_the_compiled_path_is_taken_only_where_it_applies(two_link):
    with kernels.use("numpy"):
        numpy_ctrl = PracticalSMNN(two_link, seed=1)
    with kernels.use("compiled"):
        compiled_ctrl = PracticalSMNN(two_link, seed=1)
        other = Tweaked(two_link, seed=1)  # another law: its own numpy one
        two = PracticalSMNN.stack([PracticalSMNN(two_link, seed=1), PracticalSMNN(two_link, seed=2)])
    ref = RefSample(*(np.zeros((1, 2)) for _ in range(4)))
    for ctrl in (numpy_ctrl, compiled_ctrl, other, two):
        for i in range(3):
            ctrl.compute(i * TS, np.full((ctrl.size, 2), 0.1), np.zeros((ctrl.size, 2)), ref)
    assert numpy_ctrl._fast is None and other._fast is None
    assert compiled_ctrl._fast is not None and not compiled_ctrl._fast.stale
    assert two._fast is not None and not two._fast.stale  # a batch takes it as its members do
    compiled_ctrl.reset()
    assert compiled_ctrl._fast is None  # made again at the next first sample


def _preset_after(samples: int, n: int, seed: int):
    """The compiled preset after ``samples`` of ``n`` synthetic samples, and the samples."""
    robot_name, name, options = OPTIONS["preset"]
    ctrl = _controller(robot_name, name, options, "compiled")
    t, q, v, refs = _states(ctrl.robot, n, seed=seed)
    for i in range(samples):
        ctrl.compute(t[i], q[i : i + 1], v[i : i + 1], refs[i])
    return ctrl, (t, q, v, refs)


def test_a_copied_controller_goes_on_as_the_original():
    """Pickled mid-run (a study's worker), the copy's state is copied into its own buffers."""
    ctrl, (t, q, v, refs) = _preset_after(30, 60, seed=5)
    copy = pickle.loads(pickle.dumps(ctrl))
    for i in range(30, 60):
        a = ctrl.compute(t[i], q[i : i + 1], v[i : i + 1], refs[i])
        b = copy.compute(t[i], q[i : i + 1], v[i : i + 1], refs[i])
        assert np.array_equal(a, b)  # one process, one code path: bits
    assert np.array_equal(ctrl.W, copy.W) and np.array_equal(ctrl.eps, copy.eps)
    assert not np.shares_memory(ctrl.eps, copy.eps)


def test_the_step_kernel_rejects_bad_state_with_a_clear_error():
    ctrl, (t, q, v, refs) = _preset_after(2, 3, seed=6)
    fast = ctrl._fast
    args = (ctrl.dynamics.model, ctrl.dynamics.data, 2 * TS, TS, q[2:3], v[2:3], refs[2])
    net = (ctrl.W, ctrl.V, ctrl.m, ctrl.s)
    with pytest.raises(ValueError, match="state: wrong type, shape or layout"):
        kernels.module().practical_step(*args, net, fast.constants, fast.state[:-1], fast.ints, fast.bools, 0)
    with pytest.raises(ValueError, match="q: wrong shape"):
        kernels.module().practical_step(
            *args[:4], q[2:3, :2], *args[5:], net, fast.constants, fast.state, fast.ints, fast.bools, 0
        )


def test_a_batch_member_is_its_single_run_bit_for_bit():
    """Members differ in gains, limits and seeds; one drops out half-way (as a diverged one does)."""
    robot = load_robot("ur5")
    options = [dict(seed=i, torque_limit=6.0 + 4 * i, gain=150.0 + 50 * i) for i in range(3)]
    with kernels.use("compiled"):
        singles = [make_controller("smnn:practical", robot, **o) for o in options]
        batch = PracticalSMNN.stack([make_controller("smnn:practical", robot, **o) for o in options])
    t, q, v, refs = _states(robot, 500, seed=9)
    rows = np.arange(3)
    rng = np.random.default_rng(1)
    offsets = rng.normal(scale=0.05, size=(3, robot.nv))  # each member its own state
    for i in range(500):
        if i == 250:
            batch.keep(rows != 1)
            rows = rows[rows != 1]
        qb, vb = q[i] + offsets[rows], v[i] + offsets[rows]
        got = batch.compute(t[i], qb, vb, refs[i])  # one shared reference row
        logs = batch.log_values(batch.log_shapes())
        for j, r in enumerate(rows):
            want = singles[r].compute(t[i], qb[j : j + 1], vb[j : j + 1], refs[i])
            assert np.array_equal(got[j], want[0]), (i, r)  # one process, the same operations: bits
            for name, arr in singles[r].log_values(batch.log_shapes()).items():
                assert np.array_equal(logs[name][j], arr[0]), (i, r, name)
    assert batch._fast is not None and not batch._fast.stale
