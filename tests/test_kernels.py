"""The compiled kernels (smnn_pin._kernels) and the numpy path compute the same loop.

Both implementations run in this process and are compared with each other (never
with stored numbers), to a rounding bound (tests/tolerances.py): they are two code
paths. The plant's run the same operations on the same Pinocchio library (on this
machine they agree bit for bit), but a sin() may round differently in numpy and in
libm (the disturbance), the SMNN's network sums its matrix-vector products in index
order where numpy's BLAS may not, and its exp() is libm's. One pass of Pinocchio's
recursions rounds like n = 10 nv operations; a loop of N RK4 steps accumulates N of
them (the loops here are short, 0.2-0.4 s, before the adaptive laws' chaos shows, so
nothing amplifies them: measured gaps sit 1e-4 below that bound). A wrong term, a
wrong RK4 stage or a wrong constant in a kernel moves the state by far more.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from tolerances import assert_within_rounding

from smnn_pin import Scenario, kernels, run
from smnn_pin.controllers import ComputedTorque
from smnn_pin.controllers.computed_torque import computed_torque
from smnn_pin.controllers.rbf import RBFEval, evaluate
from smnn_pin.controllers.smnn import adaptation_rates
from smnn_pin.dynamics import BatchModel
from smnn_pin.exceptions import ConfigurationError
from smnn_pin.plants import Disturbance, Friction, Plant, PlantBatch
from smnn_pin.references import RefSample
from smnn_pin.robot import Payload, load_robot


def test_the_compiled_kernels_are_built():
    """`make` builds them; every other test here needs them (no silent skip)."""
    assert kernels._MODULE is not None, kernels._LOAD_ERROR


def _close(a: np.ndarray, b: np.ndarray, n: float, scale: float | None = None, what: str = "") -> None:
    """Equal to ``n`` roundings of ``scale`` (default: a's largest entry) with the suite's margin."""
    scale = float(np.abs(a).max()) if scale is None else scale
    assert_within_rounding(a, b, n=n, scale=scale, what=what)


CASES = {
    # friction (Case 2), payload at 0.1 s, disturbance at 0.2 s, RK4 h = 0.1 ms
    "paper-arm": dict(controller="ct", case=2, horizon=0.4, payload_time=0.1, disturbance_time=0.2),
    # 6 joints at the URDF torque limits, h = 1 ms
    "ur5-limits": dict(robot="ur5", controller="ct", horizon=0.3, substep=1e-3, torque_limit="urdf"),
    # continuous joints: RK4 on the manifold
    "continuous": dict(
        robot="double_pendulum_continuous", controller="ct", case=2, horizon=0.3, substep=1e-3
    ),
    # the adaptive laws over a short horizon (before their chaos shows)
    "smnn": dict(controller="smnn", case=2, horizon=0.2, seed=3),
    "practical-ur5": dict(robot="ur5", controller="smnn:practical", horizon=0.2, substep=1e-3, seed=1),
    "weighted-ur5": dict(robot="ur5", controller="smnn:weighted", horizon=0.2, substep=1e-3, seed=2),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_compiled_and_numpy_runs_agree(name):
    sc = Scenario(**CASES[name])
    with kernels.use("compiled"):
        fast = run(sc)
    with kernels.use("numpy"):
        slow = run(sc)
    assert fast.config["kernel"] == "compiled" and slow.config["kernel"] == "numpy"
    n = round(sc.horizon / sc.substep) * 10 * fast.v.shape[1]  # N RK4 steps of nv-joint recursions
    q_scale = float(np.abs(fast.q).max())  # e = q_m - q rounds like q
    for field, scale in (("q", q_scale), ("v", None), ("tau", None), ("e", q_scale)):
        _close(getattr(fast, field), getattr(slow, field), n=n, scale=scale, what=f"{name} {field}")
    assert np.abs(fast.v).max() > 0.1  # the arm moved


@pytest.mark.parametrize("euclidean", [True, False])
def test_compiled_batch_advance_is_the_numpy_advance_per_member(euclidean):
    """Five plants with different friction, disturbances and payloads, one call, both paths."""
    robot = load_robot("two_link_wai2003" if euclidean else "double_pendulum_continuous")
    nv = robot.nv
    plants = []
    for i in range(5):
        r = robot.copy()
        if i % 2:
            r.set_payload(Payload(0.5 * i, r.end_effector))
        plants.append(
            Plant(
                r,
                friction=Friction.create(nv, 2.0 * i, 0.1 * i) if i % 3 else None,
                disturbance=Disturbance.create(nv, 1.0 + i, omega=3.0 + i, t_on=0.0005 * i)
                if i != 2
                else None,
            )
        )
    rng = np.random.default_rng(0)
    q = np.array(
        [pin.randomConfiguration(robot.model, -np.ones(robot.nq), np.ones(robot.nq)) for _ in range(5)]
    )
    v, tau = rng.normal(size=(5, nv)), rng.normal(size=(5, nv)) * 5
    with kernels.use("compiled"):
        fast = PlantBatch(plants).advance(0.0, q, v, tau, 10, 1e-4)
    with kernels.use("numpy"):
        slow = PlantBatch(plants).advance(0.0, q, v, tau, 10, 1e-4)
    for a, b in zip(fast, slow):
        _close(a, b, n=10 * 10 * nv)  # 10 RK4 steps of nv-joint recursions
    assert np.abs(fast[1] - v).max() > 1e-4  # it moved
    single = [plants[i].batch_of_one() for i in range(5)]
    with kernels.use("compiled"):
        for i, pb in enumerate(single):
            pb.reset()
            qi, vi = pb.advance(0.0, q[i : i + 1], v[i : i + 1], tau[i : i + 1], 10, 1e-4)
            # same process, same compiled path, a batch of one vs of five: bit for bit by design
            assert np.array_equal(qi[0], fast[0][i]) and np.array_equal(vi[0], fast[1][i])


def test_compiled_mass_matrices_are_pinocchios():
    robot = load_robot("ur5")
    q = np.array([pin.randomConfiguration(robot.model) for _ in range(7)])
    with kernels.use("compiled"):
        m = BatchModel(robot.model).mass_matrix(q)
    for qi, mi in zip(q, m):
        want = pin.crba(robot.model, robot.data, qi)
        _close(mi, want, n=10 * robot.nv)  # one pass of the recursion
        assert np.array_equal(mi, mi.T)  # the lower triangle is a copy of the upper: exact


def _networks(b: int, n_in: int, n_out: int, k: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    W, V = rng.uniform(-1, 1, (b, n_out, k)), rng.uniform(-1, 1, (b, k, n_in))
    m, s = rng.uniform(-1, 1, (b, k)), rng.uniform(0.5, 1.5, (b, k)) * rng.choice([-1, 1], (b, k))
    e, S = rng.normal(size=(b, n_in)), rng.normal(size=(b, n_out)) * 3
    eta = rng.uniform(1, 50, (b, 5))
    return W, V, m, s, e, S, eta


@pytest.mark.parametrize("shape", [(5, 2, 2, 20), (6, 6, 6, 7), (1, 3, 4, 1)])
def test_compiled_network_and_adaptation_are_the_numpy_ones(shape):
    """Eq. 8 (output, Jacobian diagonals) and one Euler step of Eqs. 17-20, B networks, both paths."""
    W, V, m, s, e, S, eta = _networks(*shape)
    mod = kernels._MODULE
    fast, slow = evaluate(W, V, m, s, e, mod), evaluate(W, V, m, s, e)
    _, n_in, n_out, k = shape
    n = 10 * (n_in + k + n_out)  # dot products over inputs and hidden units, an exp() per unit
    for name, a, b in zip(RBFEval._fields, fast, slow):
        assert a.shape == b.shape, name
        _close(a, b, n=n, what=name)
    assert np.abs(slow.q_s).max() > 1e-3  # not a trivially zero network
    dt = 1e-3
    params = [a.copy() for a in (W, V, m, s)]
    mod.rbf_adapt(*params, S, e, slow.q, slow.q_v, slow.q_m, slow.q_s, eta, dt)
    rates = adaptation_rates(S, e, W, slow, eta)
    for before, after, rate in zip((W, V, m, s), params, rates):
        _close(after, before + dt * rate, n=n, scale=np.abs(before).max() + dt * np.abs(rate).max())
        assert np.abs(after - before).max() > 1e-6  # it adapted
    # a member's numbers do not depend on the batch it is in (same process, same compiled path: bits)
    i = len(W) - 1
    one = evaluate(W[i:], V[i:], m[i:], s[i:], e[i:], mod)
    assert all(np.array_equal(a[0], b[i]) for a, b in zip(one, fast))


@pytest.mark.parametrize("name", ["two_link_wai2003", "ur5"])
def test_compiled_computed_torque_is_the_numpy_law(name):
    """``ct_step`` is Eq. 34 as :func:`computed_torque` computes it, for one member and for a batch."""
    robot = load_robot(name)
    rng = np.random.default_rng(7)
    b, nv = 3, robot.nv
    q, v, qm, dqm, ddqm = (rng.uniform(-1.5, 1.5, (b, nv)) for _ in range(5))
    lam = rng.uniform(5.0, 30.0, (b, nv))
    kd, kp = 2.0 * lam, lam**2
    dyn = BatchModel(robot.model)
    want = computed_torque(dyn, q, v, qm - q, dqm - v, ddqm, kd, kp)
    mod = kernels._MODULE
    got = mod.ct_step(robot.model, robot.data, q, v, qm, dqm, ddqm, kd, kp)
    _close(got, want, n=10 * nv, what=f"{name} ct_step, a batch")  # one RNEA pass (and 4 roundings of a)
    # one member, the reference rows and the gains shared (1, nv): the member's own torque
    one = mod.ct_step(robot.model, robot.data, q[1:2], v[1:2], qm[1:2], dqm[1:2], ddqm[1:2], kd[1:2], kp[1:2])
    _close(one[0], want[1], n=10 * nv, what=f"{name} ct_step, one member")
    shared = mod.ct_step(robot.model, robot.data, q, v, qm[:1], dqm[:1], ddqm[:1], kd[:1], kp[:1])
    want_shared = computed_torque(dyn, q, v, qm[:1] - q, dqm[:1] - v, ddqm[:1], kd[:1], kp[:1])
    _close(shared, want_shared, n=10 * nv, what=f"{name} ct_step, shared rows")
    assert np.abs(want).max() > 1.0  # the law did something
    # the controller takes it for a single member when compiled, numpy otherwise and for a stack
    ref = RefSample(qm[:1] * 0, qm[:1], dqm[:1], ddqm[:1])
    with kernels.use("compiled"):
        fast = ComputedTorque(robot, lam=12.0)
        stacked = ComputedTorque.stack([fast, ComputedTorque(robot, lam=12.0)])
    with kernels.use("numpy"):
        slow = ComputedTorque(robot, lam=12.0)
    assert fast._compiled and not slow._compiled and not stacked._compiled
    tau_fast, tau_slow = fast.compute(0.0, q[:1], v[:1], ref), slow.compute(0.0, q[:1], v[:1], ref)
    _close(tau_fast, tau_slow, n=10 * nv, what=f"{name} ComputedTorque.compute")


def test_the_computed_torque_kernel_rejects_bad_arrays_with_a_clear_error():
    robot = load_robot("two_link_wai2003")
    mod, z = kernels._MODULE, np.zeros((1, 2))
    with pytest.raises(ValueError, match="qm: wrong shape"):
        mod.ct_step(robot.model, robot.data, z, z, np.zeros((1, 3)), z, z, z, z)
    with pytest.raises(ValueError, match="q: must be a numpy array with 2 axes"):
        mod.ct_step(robot.model, robot.data, np.zeros(2), z, z, z, z, z, z)
    with pytest.raises(ValueError, match="kp: wrong shape"):
        mod.ct_step(robot.model, robot.data, np.zeros((2, 2)), np.zeros((2, 2)), z, z, z, z, np.zeros((3, 2)))
    pendulum = load_robot("double_pendulum_continuous")
    with pytest.raises(ValueError, match="a Euclidean robot"):
        mod.ct_step(pendulum.model, pendulum.data, np.zeros((1, 4)), z, z, z, z, z, z)
    # non-contiguous and integer inputs are converted, not misread
    tau = mod.ct_step(robot.model, robot.data, np.ones((1, 4))[:, ::2], z.astype(int), z, z, z, z, z)
    _close(tau[0], pin.rnea(robot.model, robot.data, np.ones(2), np.zeros(2), np.zeros(2)), n=20)


def test_the_network_kernel_rejects_bad_arrays_with_a_clear_error():
    W, V, m, s, e, S, eta = _networks(3, 2, 2, 4)
    mod = kernels._MODULE
    ev = evaluate(W, V, m, s, e)
    with pytest.raises(ValueError, match="e: wrong shape"):
        mod.rbf_evaluate(W, V, m, s, e[:, :1])
    with pytest.raises(ValueError, match="W: must be a numpy array with 3 axes"):
        mod.rbf_evaluate(W[0], V, m, s, e)
    with pytest.raises(ValueError, match="W: must be a writable C-contiguous float64 array"):
        mod.rbf_adapt(np.asfortranarray(W), V, m, s, S, e, ev.q, ev.q_v, ev.q_m, ev.q_s, eta, 1e-3)
    frozen = s.copy()
    frozen.flags.writeable = False
    with pytest.raises(ValueError, match="s: must be a writable"):
        mod.rbf_adapt(W, V, m, frozen, S, e, ev.q, ev.q_v, ev.q_m, ev.q_s, eta, 1e-3)
    with pytest.raises(ValueError, match="eta: wrong shape"):
        mod.rbf_adapt(W, V, m, s, S, e, ev.q, ev.q_v, ev.q_m, ev.q_s, eta[:, :4], 1e-3)


def test_the_kernel_rejects_bad_arrays_with_a_clear_error():
    robot = load_robot("two_link_wai2003")
    kern = kernels._MODULE.Kernel([robot.model])
    kern.configure(1, 1e-3, True, 1)
    with pytest.raises(ValueError, match="tau: wrong shape"):
        kern.step(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 3)), 0.0, False)
    with pytest.raises(ValueError, match="q: wrong shape"):
        kern.step(np.zeros((2, 2)), np.zeros((1, 2)), np.zeros((1, 2)), 0.0, False)
    with pytest.raises(ValueError, match="configure"):
        kern.configure(0, 1e-3, True, 1)
    # non-contiguous and integer inputs are converted, not misread
    q = np.zeros((1, 4))[:, ::2]
    out_q, out_v, sq = kern.step(q, np.zeros((1, 2), dtype=int), np.ones((1, 2)), 0.0, False)
    assert out_q.shape == (1, 2) and np.all(np.isfinite(out_v)) and np.abs(out_v).max() > 0
    # summed in C++ vs numpy's dot: 4 squares
    assert_within_rounding(sq, np.vdot(out_q, out_q) + np.vdot(out_v, out_v), n=4, scale=sq)


def test_kernel_choice_errors_and_warnings(monkeypatch):
    monkeypatch.setenv(kernels.ENV, "fortran")
    with pytest.raises(ConfigurationError, match="SMNN_PIN_KERNEL must be one of"):
        kernels.compiled()
    monkeypatch.setenv(kernels.ENV, "numpy")
    assert kernels.active() == "numpy"
    monkeypatch.setenv(kernels.ENV, "auto")
    assert kernels.active() == "compiled"
    # as if the extension had not been built
    monkeypatch.setattr(kernels, "_MODULE", None)
    monkeypatch.setattr(kernels, "_LOAD_ERROR", "were not built at install (no compiler)")
    monkeypatch.setattr(kernels, "_warned", False)
    with pytest.warns(kernels.KernelFallbackWarning, match="numpy path runs .* not built at install"):
        assert kernels.active() == "numpy"
    monkeypatch.setenv(kernels.ENV, "compiled")
    with pytest.raises(ConfigurationError, match="not built"):
        kernels.compiled()
    with pytest.raises(ConfigurationError, match="kernel must be one of"):
        with kernels.use("gpu"):
            pass


def test_the_build_record_decides_before_the_extension_loads(monkeypatch, tmp_path):
    """A record naming another pin, a failed build or no record at all: the numpy path, and why."""
    record = tmp_path / "_build_info.json"
    monkeypatch.setattr(kernels, "BUILD_INFO", record)
    module, why = kernels._load()
    assert module is None and "no build record (_build_info.json)" in why
    record.write_text('{"pin": "0.0.1", "kernels": true, "reason": ""}')
    module, why = kernels._load()
    assert module is None
    assert f"built against pin 0.0.1 but pin {kernels.running_pin()} is installed" in why
    record.write_text('{"pin": "0.0.1", "kernels": false, "reason": "no C++ compiler: g++ not found"}')
    assert kernels._load() == (None, "were not built at install (no C++ compiler: g++ not found)")
    record.write_text("{not json")
    assert "unreadable build record" in kernels._load()[1]
    record.write_text(f'{{"pin": "{kernels.running_pin()}", "kernels": true, "reason": ""}}')
    assert kernels._load()[0] is kernels._MODULE is not None  # the same pin: the extension loads
