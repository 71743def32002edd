// smnn_pin._kernels: the per-sample hot loops in C++, against the pin wheel's own Pinocchio.
//
// What the Python API of Pinocchio cannot do without one Python call per RK4 stage or per member:
//   * Kernel.advance: n_sub classical RK4 steps of B plants with the torque held (ZOH), friction
//     F = b q' + c sgn(q') and disturbance TL = a sin(w t) (switched on at t_on), ABA in Pinocchio's
//     WORLD convention; Euclidean robots (one multiply-add per stage, the numpy path's order of
//     operations) and robots with continuous joints (stages through pinocchio::integrate).
//   * Kernel.crba: M(q) of B members, symmetric (what pin.crba returns).
//   * rbf_evaluate, rbf_adapt: the SMNN's RBF network (Eq. 8) and its adaptation laws (Eqs. 17-20)
//     for B members, one call each per sample instead of some thirty small numpy operations.
// Each member has its own model pointer (the pin.Model objects stay owned by Python) and its own
// Data; members are independent, so a member's numbers do not depend on the batch it is in.
// The numpy implementation in smnn_pin/plant.py, smnn_pin/dynamics.py and smnn_pin/controllers/
// (rbf.py, smnn.py) is the reference; see
// smnn_pin/kernels.py for how one is chosen. Built with -ffp-contract=off: no fused multiply-add,
// every elementwise operation rounds as numpy's does.

#include <Python.h>

#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <boost/python.hpp>

#ifdef _OPENMP
  #include <omp.h>
#endif

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <Eigen/LU>

namespace bp = boost::python;
using Model = pinocchio::Model;
using Data = pinocchio::Data;
using Vec = Eigen::VectorXd;
using VecMap = Eigen::Map<Vec>;
using CVecMap = Eigen::Map<const Vec>;

namespace
{

  // Any float array-like as a C-contiguous float64 array of the expected shape (converted
  // when it is not one already; `copy`: always a new array, the caller may write to it).
  bp::object as_array(const bp::object & obj, std::vector<npy_intp> shape, const char * name, bool copy)
  {
    const int ndim = static_cast<int>(shape.size());
    int flags = NPY_ARRAY_C_CONTIGUOUS | NPY_ARRAY_ALIGNED | (copy ? NPY_ARRAY_ENSURECOPY : 0);
    PyObject * arr = PyArray_FROMANY(obj.ptr(), NPY_DOUBLE, ndim, ndim, flags);
    if (arr == nullptr)
      bp::throw_error_already_set();
    bp::object out{bp::handle<>(arr)};
    auto * a = reinterpret_cast<PyArrayObject *>(arr);
    for (int i = 0; i < ndim; ++i)
      if (PyArray_DIM(a, i) != shape[i])
        throw std::invalid_argument(std::string(name) + ": wrong shape");
    return out;
  }

  double * data_of(const bp::object & arr)
  {
    return static_cast<double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(arr.ptr())));
  }

  // One member's scratch vectors, allocated once.
  struct Work
  {
    Vec q[4], v[4], a[4], tau_eff, dv, qs;
    Work(int nq, int nv)
    : tau_eff(nv)
    , dv(nv)
    , qs(nq)
    {
      for (int s = 0; s < 4; ++s)
      {
        q[s].resize(nq);
        v[s].resize(nv);
        a[s].resize(nv);
      }
    }
  };

  class Kernel
  {
  public:
    explicit Kernel(const bp::list & models)
    : owners_(models)
    {
      const long b = bp::len(models);
      if (b < 1)
        throw std::invalid_argument("Kernel: needs at least one model");
      for (long i = 0; i < b; ++i)
      {
        const Model & m = bp::extract<const Model &>(models[i]);
        models_.push_back(&m);
      }
      nq_ = models_[0]->nq;
      nv_ = models_[0]->nv;
      for (const Model * m : models_)
        if (m->nq != nq_ || m->nv != nv_ || m->njoints != models_[0]->njoints)
          throw std::invalid_argument("Kernel: members of different robots");
      reserve(1);
      visc_.assign(b * nv_, 0.0);
      coul_.assign(b * nv_, 0.0);
      amp_.assign(b * nv_, 0.0);
      omega_.assign(b, 0.0);
      t_on_.assign(b, HUGE_VAL);
    }

    int size() const
    {
      return static_cast<int>(models_.size());
    }

    // Scratch (Data, vectors) for `threads` threads. Members share a robot, so one Data fits
    // any member's model; each thread reuses its own (cache-friendly; the algorithms
    // overwrite what they read, so a member's numbers do not depend on which it gets).
    void reserve(int threads)
    {
      while (static_cast<int>(datas_.size()) < std::max(threads, 1))
      {
        datas_.emplace_back(*models_[0]);
        work_.emplace_back(nq_, nv_);
      }
    }

    static int thread_id()
    {
#ifdef _OPENMP
      return omp_get_thread_num();
#else
      return 0;
#endif
    }

    // The members' friction b, c (B, nv) (any_fric: some member has friction) and disturbance
    // amplitude (B, nv), omega, t_on (B,); copied. Until set: none.
    void set_external(
      bp::object visc_obj,
      bp::object coul_obj,
      bp::object amp_obj,
      bp::object omega_obj,
      bp::object t_on_obj,
      bool any_fric)
    {
      const npy_intp B = size(), nv = nv_;
      auto copy_in = [&](std::vector<double> & to, const bp::object & obj, std::vector<npy_intp> shape,
                         const char * name) {
        const double * d = data_of(as_array(obj, shape, name, false));
        to.assign(d, d + (shape.size() == 2 ? B * nv : B));
      };
      copy_in(visc_, visc_obj, {B, nv}, "viscous");
      copy_in(coul_, coul_obj, {B, nv}, "coulomb");
      copy_in(amp_, amp_obj, {B, nv}, "amplitude");
      copy_in(omega_, omega_obj, {B}, "omega");
      copy_in(t_on_, t_on_obj, {B}, "t_on");
      any_fric_ = any_fric;
    }

    // The RK4 of every member on raw C-contiguous (B, nq), (B, nv) buffers, q and v in place.
    void advance_raw(
      double * q,
      double * v,
      const double * tau,
      double t0,
      int n_sub,
      double h,
      bool dist,
      bool euclidean,
      int threads)
    {
      const Py_ssize_t B = size(), nq = nq_, nv = nv_;
      reserve(threads);
      std::string error;
      Py_BEGIN_ALLOW_THREADS;
#pragma omp parallel for schedule(static) num_threads(threads > 1 ? threads : 1)
      for (Py_ssize_t i = 0; i < B; ++i)
      {
        try
        {
          const int id = thread_id();
          Member m{
            *models_[i],
            datas_[id],
            work_[id],
            CVecMap(tau + i * nv, nv),
            CVecMap(visc_.data() + i * nv, nv),
            CVecMap(coul_.data() + i * nv, nv),
            CVecMap(amp_.data() + i * nv, nv),
            omega_[i],
            t_on_[i],
            any_fric_,
            dist};
          VecMap qi(q + i * nq, nq), vi(v + i * nv, nv);
          if (euclidean)
            m.rk4(qi, vi, t0, n_sub, h);
          else
            m.rk4_lie(qi, vi, t0, n_sub, h);
        }
        catch (const std::exception & exc)
        {
#pragma omp critical
          error = exc.what();
        }
      }
      Py_END_ALLOW_THREADS;
      if (!error.empty())
        throw std::runtime_error(error);
    }

    // What stays fixed during a run: RK4 substeps per sample and their size, the integrator
    // (Euclidean or on the manifold), threads.
    void configure(int n_sub, double h, bool euclidean, int threads)
    {
      if (n_sub < 1 || !(h > 0))
        throw std::invalid_argument("configure: n_sub >= 1 and h > 0 required");
      n_sub_ = n_sub;
      h_ = h;
      euclidean_ = euclidean;
      threads_ = threads;
    }

    // The RK4 of every member with the configured n_sub, h, integrator and threads, on fresh
    // copies of q and v: returns (q, v, |q|^2 + |v|^2) at t0 + n_sub h (the inputs are kept).
    bp::tuple step(bp::object q_obj, bp::object v_obj, bp::object tau_obj, double t0, bool dist)
    {
      if (n_sub_ < 1)
        throw std::invalid_argument("step: configure() first");
      const npy_intp B = size();
      // The outputs are new arrays holding copies of q and v, advanced in place.
      bp::object q = as_array(q_obj, {B, nq_}, "q", true), v = as_array(v_obj, {B, nv_}, "v", true);
      bp::object tau = as_array(tau_obj, {B, nv_}, "tau", false);
      double * qd = data_of(q);
      double * vd = data_of(v);
      advance_raw(qd, vd, data_of(tau), t0, n_sub_, h_, dist, euclidean_, threads_);
      // |q|^2 + |v|^2 over all members, for the loop's divergence check (NaN if any is NaN).
      double sq = 0.0, sv = 0.0;
      for (npy_intp i = 0; i < B * nq_; ++i)
        sq += qd[i] * qd[i];
      for (npy_intp i = 0; i < B * nv_; ++i)
        sv += vd[i] * vd[i];
      return bp::make_tuple(q, v, sq + sv);
    }

    // M(q) (B, nv, nv) by CRBA (LOCAL convention, as pin.crba), made symmetric: a new array.
    bp::object crba(bp::object q_obj, int threads)
    {
      const npy_intp B = size(), nq = nq_, nv = nv_;
      bp::object q_arr = as_array(q_obj, {B, nq}, "q", false);
      npy_intp dims[3] = {B, nv, nv};
      bp::object out_arr(bp::handle<>(PyArray_SimpleNew(3, dims, NPY_DOUBLE)));
      const double * q = data_of(q_arr);
      double * out = data_of(out_arr);
      reserve(threads);
      Py_BEGIN_ALLOW_THREADS;
#pragma omp parallel for schedule(static) num_threads(threads > 1 ? threads : 1)
      for (npy_intp i = 0; i < B; ++i)
      {
        Data & d = datas_[thread_id()];
        d.M.fill(0.0);
        pinocchio::crba(*models_[i], d, CVecMap(q + i * nq, nq), pinocchio::Convention::LOCAL);
        d.M.triangularView<Eigen::StrictlyLower>() =
          d.M.transpose().triangularView<Eigen::StrictlyLower>();
        // Row-major (numpy) output: M is symmetric, so its column-major storage is the same.
        Eigen::Map<Eigen::MatrixXd>(out + i * nv * nv, nv, nv) = d.M;
      }
      Py_END_ALLOW_THREADS;
      return out_arr;
    }

  private:
    struct Member
    {
      const Model & model;
      Data & data;
      Work & w;
      CVecMap tau, visc, coul, amp;
      double omega, t_on;
      bool fric, dist;

      // q'' = ABA(q, v, tau - F(v) - TL(t)), the numpy path's operations in its order.
      void acc(double t, const Vec & q, const Vec & v, Vec & a, Vec & tau_eff) const
      {
        const long n = v.size();
        const bool on = dist && t >= t_on;
        if (!fric && !on)
        {
          a = pinocchio::aba(model, data, q, v, tau, pinocchio::Convention::WORLD);
          return;
        }
        const double s = on ? std::sin(omega * t) : 0.0;
        for (long j = 0; j < n; ++j)
        {
          double ext;
          if (fric)
          {
            const double vj = v[j];
            const double sg = vj > 0 ? 1.0 : (vj < 0 ? -1.0 : (vj == 0 ? 0.0 : vj));
            ext = visc[j] * vj + coul[j] * sg;
            if (on)
              ext = ext + amp[j] * s;
          }
          else
            ext = amp[j] * s;
          tau_eff[j] = tau[j] - ext;
        }
        a = pinocchio::aba(model, data, q, v, tau_eff, pinocchio::Convention::WORLD);
      }

      // Classical RK4 on X = (q, v): X_s = X + c_s h K_{s-1}; X+ = X + h/6 (K1 + 2 (K2 + K3) + K4).
      void rk4(VecMap & q, VecMap & v, double t0, int n_sub, double h) const
      {
        const long n = v.size();
        const double h2 = 0.5 * h, h6 = h / 6.0;
        Vec *sq = w.q, *sv = w.v, *sa = w.a;
        sq[0] = q;
        sv[0] = v;
        for (int j = 0; j < n_sub; ++j)
        {
          const double t = t0 + j * h;
          acc(t, sq[0], sv[0], sa[0], w.tau_eff);
          for (long i = 0; i < n; ++i)
          {
            sq[1][i] = sq[0][i] + sv[0][i] * h2;
            sv[1][i] = sv[0][i] + sa[0][i] * h2;
          }
          acc(t + h2, sq[1], sv[1], sa[1], w.tau_eff);
          for (long i = 0; i < n; ++i)
          {
            sq[2][i] = sq[0][i] + sv[1][i] * h2;
            sv[2][i] = sv[0][i] + sa[1][i] * h2;
          }
          acc(t + h2, sq[2], sv[2], sa[2], w.tau_eff);
          for (long i = 0; i < n; ++i)
          {
            sq[3][i] = sq[0][i] + sv[2][i] * h;
            sv[3][i] = sv[0][i] + sa[2][i] * h;
          }
          acc(t + h, sq[3], sv[3], sa[3], w.tau_eff);
          for (long i = 0; i < n; ++i)
          {
            double dq = sv[1][i] + sv[2][i];
            dq *= 2.0;
            dq += sv[0][i];
            dq += sv[3][i];
            dq *= h6;
            double dv = sa[1][i] + sa[2][i];
            dv *= 2.0;
            dv += sa[0][i];
            dv += sa[3][i];
            dv *= h6;
            sq[0][i] += dq;
            sv[0][i] += dv;
          }
        }
        q = sq[0];
        v = sv[0];
      }

      // RK4 on the configuration manifold: stages through pinocchio::integrate (smnn_pin's _rk4_lie).
      void rk4_lie(VecMap & q_out, VecMap & v_out, double t0, int n_sub, double h) const
      {
        const long n = v_out.size();
        const double h2 = 0.5 * h;
        Vec q = q_out, v = v_out, a1(n), a2(n), a3(n), a4(n), v2(n), v3(n), v4(n), qs(q.size()),
            dv(n), tau_eff(n);
        for (int j = 0; j < n_sub; ++j)
        {
          const double t = t0 + j * h;
          acc(t, q, v, a1, tau_eff);
          for (long i = 0; i < n; ++i)
          {
            v2[i] = v[i] + h2 * a1[i];
            dv[i] = h2 * v[i];
          }
          pinocchio::integrate(model, q, dv, qs);
          acc(t + h2, qs, v2, a2, tau_eff);
          for (long i = 0; i < n; ++i)
          {
            v3[i] = v[i] + h2 * a2[i];
            dv[i] = h2 * v2[i];
          }
          pinocchio::integrate(model, q, dv, qs);
          acc(t + h2, qs, v3, a3, tau_eff);
          for (long i = 0; i < n; ++i)
          {
            v4[i] = v[i] + h * a3[i];
            dv[i] = h * v3[i];
          }
          pinocchio::integrate(model, q, dv, qs);
          acc(t + h, qs, v4, a4, tau_eff);
          const double h6 = h / 6.0;
          for (long i = 0; i < n; ++i)
            dv[i] = h6 * ((v[i] + 2.0 * (v2[i] + v3[i])) + v4[i]);
          pinocchio::integrate(model, q, dv, qs);
          q = qs;
          for (long i = 0; i < n; ++i)
            v[i] = v[i] + h6 * ((a1[i] + 2.0 * (a2[i] + a3[i])) + a4[i]);
        }
        q_out = q;
        v_out = v;
      }
    };

    bp::list owners_;
    std::vector<const Model *> models_;
    std::vector<Data> datas_;
    std::vector<Work> work_;
    std::vector<double> visc_, coul_, amp_, omega_, t_on_;
    bool any_fric_ = false, euclidean_ = true;
    int nq_ = 0, nv_ = 0, n_sub_ = 0, threads_ = 1;
    double h_ = 0.0;
  };

  // ---------------------------------------------------------------- the SMNN's RBF network
  // smnn_pin/controllers/rbf.py (Eq. 8) and smnn.py (Eqs. 17-20) are the reference: the same
  // elementwise operations in the same order; the sums of the matrix-vector products run in
  // index order (numpy's BLAS may sum otherwise: the two agree to rounding). Member by member,
  // so a member's numbers do not depend on the batch it is in.

  // A float64 C-contiguous writable array of this shape, updated in place (not converted).
  double * in_place(const bp::object & obj, std::vector<npy_intp> shape, const char * name)
  {
    if (!PyArray_Check(obj.ptr()))
      throw std::invalid_argument(std::string(name) + ": must be a numpy array (updated in place)");
    auto * a = reinterpret_cast<PyArrayObject *>(obj.ptr());
    if (PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_IS_C_CONTIGUOUS(a) || !PyArray_ISWRITEABLE(a))
      throw std::invalid_argument(std::string(name) + ": must be a writable C-contiguous float64 array");
    const int ndim = static_cast<int>(shape.size());
    bool ok = PyArray_NDIM(a) == ndim;
    for (int i = 0; ok && i < ndim; ++i)
      ok = PyArray_DIM(a, i) == shape[i];
    if (!ok)
      throw std::invalid_argument(std::string(name) + ": wrong shape");
    return static_cast<double *>(PyArray_DATA(a));
  }

  bp::object new_array(std::vector<npy_intp> shape)
  {
    PyObject * arr = PyArray_SimpleNew(static_cast<int>(shape.size()), shape.data(), NPY_DOUBLE);
    if (arr == nullptr)
      bp::throw_error_already_set();
    return bp::object{bp::handle<>(arr)};
  }

  npy_intp dim_of(const bp::object & obj, int axis, const char * name, int ndim)
  {
    if (!PyArray_Check(obj.ptr()) || PyArray_NDIM(reinterpret_cast<PyArrayObject *>(obj.ptr())) != ndim)
      throw std::invalid_argument(std::string(name) + ": must be a numpy array with " + std::to_string(ndim) + " axes");
    return PyArray_DIM(reinterpret_cast<PyArrayObject *>(obj.ptr()), axis);
  }

  // One network (W (no, k), V (k, ni), m, s (k,)) at input e (ni,): x, Q, y and the three
  // Jacobian diagonals, rbf.evaluate's operations in its order.
  void rbf_member(
    const double * W, const double * V, const double * m, const double * s, const double * e, npy_intp no,
    npy_intp k, npy_intp ni, double * x, double * q, double * y, double * qv, double * qm, double * qs)
  {
    // x = V e and y = W Q summed in index order, one accumulator per output (vectorisable)
    std::fill(x, x + k, 0.0);
    for (npy_intp l = 0; l < ni; ++l)
      for (npy_intp j = 0; j < k; ++j)
        x[j] += V[j * ni + l] * e[l];
    for (npy_intp j = 0; j < k; ++j)
    {
      const double d = x[j] - m[j];
      const double inv_s2 = 1.0 / (s[j] * s[j]);
      double arg = -d;
      arg *= d;
      arg *= inv_s2;
      q[j] = std::exp(arg);  // Eq. 8: Q_j = exp(-(x_j - m_j)^2 / s_j^2)
      double g = 2.0 * d;
      g *= inv_s2;
      g *= q[j];
      qv[j] = -g;
      qm[j] = g;
      qs[j] = (g * d) / s[j];
    }
    std::fill(y, y + no, 0.0);
    for (npy_intp j = 0; j < k; ++j)
      for (npy_intp i = 0; i < no; ++i)
        y[i] += W[i * k + j] * q[j];
  }

  // One explicit Euler step of one network's adaptation laws (Eqs. 17-20), in place; wts: (k,) scratch.
  void adapt_member(
    double * W, double * V, double * m, double * s, const double * S, const double * e, const double * q,
    const double * qv, const double * qm, const double * qs, const double * eta, double dt, npy_intp no,
    npy_intp k, npy_intp ni, double * wts)
  {
    std::fill(wts, wts + k, 0.0);  // W^T S at the W before the step, in index order
    for (npy_intp i = 0; i < no; ++i)
      for (npy_intp j = 0; j < k; ++j)
        wts[j] += W[i * k + j] * S[i];
    for (npy_intp i = 0; i < no; ++i)  // Eq. 17
      for (npy_intp j = 0; j < k; ++j)
        W[i * k + j] += dt * (eta[0] * (S[i] * q[j]));
    for (npy_intp j = 0; j < k; ++j)
    {
      const double gv = qv[j] * wts[j];
      double * Vr = V + j * ni;
      for (npy_intp l = 0; l < ni; ++l)  // Eq. 18
        Vr[l] += dt * (eta[1] * (gv * e[l]));
      m[j] += dt * (eta[2] * (qm[j] * wts[j]));  // Eq. 19
      s[j] += dt * (eta[3] * (qs[j] * wts[j]));  // Eq. 20
    }
  }

  // B networks at inputs e: (x, Q, y, Q_V, Q_m, Q_S), rbf.evaluate's RBFEval.
  bp::tuple rbf_evaluate(
    const bp::object & W_in, const bp::object & V_in, const bp::object & m_in, const bp::object & s_in,
    const bp::object & e_in)
  {
    const npy_intp b = dim_of(W_in, 0, "W", 3), no = dim_of(W_in, 1, "W", 3), k = dim_of(W_in, 2, "W", 3);
    const npy_intp ni = dim_of(V_in, 2, "V", 3);
    bp::object W = as_array(W_in, {b, no, k}, "W", false), V = as_array(V_in, {b, k, ni}, "V", false),
               m = as_array(m_in, {b, k}, "m", false), s = as_array(s_in, {b, k}, "s", false),
               e = as_array(e_in, {b, ni}, "e", false);
    bp::object x = new_array({b, k}), q = new_array({b, k}), y = new_array({b, no}),
               qv = new_array({b, k}), qm = new_array({b, k}), qs = new_array({b, k});
    const double *pw = data_of(W), *pv = data_of(V), *pm = data_of(m), *ps = data_of(s), *pe = data_of(e);
    double *px = data_of(x), *pq = data_of(q), *py = data_of(y), *pqv = data_of(qv), *pqm = data_of(qm),
           *pqs = data_of(qs);
    for (npy_intp bi = 0; bi < b; ++bi)
    {
      const npy_intp o = bi * k;
      rbf_member(
        pw + bi * no * k, pv + o * ni, pm + o, ps + o, pe + bi * ni, no, k, ni, px + o, pq + o, py + bi * no,
        pqv + o, pqm + o, pqs + o);
    }
    return bp::make_tuple(x, q, y, qv, qm, qs);
  }

  // One explicit Euler step of the adaptation laws (Eqs. 17-20) of B networks, in place:
  // W += dt eta1 S Q^T, V += dt eta2 (Q_V W^T S) e^T, m += dt eta3 Q_m W^T S, s += dt eta4 Q_S W^T S,
  // every rate taken at the W before the step.
  void rbf_adapt(
    const bp::object & W_io, const bp::object & V_io, const bp::object & m_io, const bp::object & s_io,
    const bp::object & S_in, const bp::object & e_in, const bp::object & q_in, const bp::object & qv_in,
    const bp::object & qm_in, const bp::object & qs_in, const bp::object & eta_in, double dt)
  {
    const npy_intp b = dim_of(W_io, 0, "W", 3), no = dim_of(W_io, 1, "W", 3), k = dim_of(W_io, 2, "W", 3);
    const npy_intp ni = dim_of(V_io, 2, "V", 3);
    double *pw = in_place(W_io, {b, no, k}, "W"), *pv = in_place(V_io, {b, k, ni}, "V"),
           *pm = in_place(m_io, {b, k}, "m"), *ps = in_place(s_io, {b, k}, "s");
    bp::object S = as_array(S_in, {b, no}, "S", false), e = as_array(e_in, {b, ni}, "e", false),
               q = as_array(q_in, {b, k}, "Q", false), qv = as_array(qv_in, {b, k}, "Q_V", false),
               qm = as_array(qm_in, {b, k}, "Q_m", false), qs = as_array(qs_in, {b, k}, "Q_S", false),
               eta = as_array(eta_in, {b, 5}, "eta", false);
    const double *pS = data_of(S), *pe = data_of(e), *pq = data_of(q), *pqv = data_of(qv), *pqm = data_of(qm),
                 *pqs = data_of(qs), *peta = data_of(eta);
    std::vector<double> wts(k);
    for (npy_intp bi = 0; bi < b; ++bi)
    {
      const npy_intp o = bi * k;
      adapt_member(
        pw + bi * no * k, pv + o * ni, pm + o, ps + o, pS + bi * no, pe + bi * ni, pq + o, pqv + o, pqm + o,
        pqs + o, peta + bi * 5, dt, no, k, ni, wts.data());
    }
  }

  // ------------------------------------------------------------ the SMNN law, member by member
  // smnn_pin/controllers/practical.py (PracticalSMNN's numpy law; with every option off, smnn.py's
  // SMNN) is the reference: its operations in its order, member by member, in one call (at B = 1
  // the law's cost is numpy's per-call overhead, some eighty calls a sample).
  // smnn_pin/controllers/compiled_law.py keeps the state in three flat (B, ...) buffers (the
  // controller's attributes are views of them) laid out as below; the products
  // M U, M^-1 tau and the logged norms sum in index order, and solve() pivots as LAPACK's
  // getrf does but may round otherwise (the two paths agree to rounding).

  // numpy's elementwise semantics: NaN propagates through maximum, minimum, clip and sign.
  inline double np_max(double a, double b)
  {
    return (a >= b || a != a) ? a : b;
  }
  inline double np_min(double a, double b)
  {
    return (a <= b || a != a) ? a : b;
  }
  inline double np_sign(double x)
  {
    return x > 0 ? 1.0 : (x < 0 ? -1.0 : (x == 0 ? 0.0 : x));
  }

  // numpy's pairwise summation of n contiguous numbers (np.add.reduce's order: eight
  // accumulators per block of up to 128, halves above).
  double pairwise_sum(const double * a, npy_intp n)
  {
    if (n < 8)
    {
      double res = 0.0;
      for (npy_intp i = 0; i < n; ++i)
        res += a[i];
      return res;
    }
    if (n <= 128)
    {
      double r[8];
      for (int j = 0; j < 8; ++j)
        r[j] = a[j];
      npy_intp i = 8;
      for (; i < n - (n % 8); i += 8)
        for (int j = 0; j < 8; ++j)
          r[j] += a[i + j];
      double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
      for (; i < n; ++i)
        res += a[i];
      return res;
    }
    npy_intp half = n / 2;
    half -= half % 8;
    return pairwise_sum(a, half) + pairwise_sum(a + half, n - half);
  }

  // Flags (compiled_law.py's FLAGS) and the buffers' layouts.
  enum : int
  {
    ROBUST = 1, FIXED = 2, ADAPTIVE = 4, DEADZONE = 8, CAP = 16, LIMIT = 32, NOMINAL = 64,
    FILTER = 128, FALLBACK = 256, FB_PER_JOINT = 512, PROJECT = 1024, WEIGHTED = 2048,
  };
  // float state: eps, scale, since, held, phi, fallback, |W|, |V|, |m|, |s|, then int_e, lp_y,
  // last_y, last_s, p_e, p_s (n each), p_q, p_qv, p_qm, p_qs (k each), mbar (n n)
  constexpr npy_intp F_EPS = 0, F_SCALE = 1, F_SINCE = 2, F_HELD = 3, F_PHI = 4, F_FB = 5, F_NORMS = 6,
                     F_VEC = 10;
  // int state: n_clamped, s_clamped_total, frozen_samples; bool state: frozen, in_fb
  constexpr npy_intp I_CLAMPED = 0, I_TOTAL = 1, I_FROZEN = 2, B_FROZEN = 0, B_IN_FB = 1;
  // constants: kd, kp, fb_kd, fb_kp, limit, eps_cap, fb_s, D, D^1/2 (n each), then eta (5), s_min, phi, gain,
  // sigma, eps_max, lp_omega, fallback enter and hold times, anti-windup and bumpless (0 or 1)
  constexpr npy_intp C_SCALARS = 15;

  void * typed_in_place(const bp::object & obj, std::vector<npy_intp> shape, int type, const char * name)
  {
    if (!PyArray_Check(obj.ptr()))
      throw std::invalid_argument(std::string(name) + ": must be a numpy array (updated in place)");
    auto * a = reinterpret_cast<PyArrayObject *>(obj.ptr());
    bool ok = PyArray_TYPE(a) == type && PyArray_IS_C_CONTIGUOUS(a) && PyArray_ISWRITEABLE(a)
              && PyArray_NDIM(a) == static_cast<int>(shape.size());
    for (size_t i = 0; ok && i < shape.size(); ++i)
      ok = PyArray_DIM(a, static_cast<int>(i)) == shape[i];
    if (!ok)
      throw std::invalid_argument(std::string(name) + ": wrong type, shape or layout");
    return PyArray_DATA(a);
  }

  // One member's sample (PracticalSMNN's numpy law for this member) at t, dt > 0 after the
  // previous sample (its filter started): tau (n,); the member's state and network in place.
  // buf: scratch of 8 n + 2 k numbers.
  void practical_member(
    const Model & model, Data & data, int flags, double t, double dt, const double * q, const double * v,
    const double * qm, const double * dqm, const double * ddqm, double * W, double * V, double * m, double * s,
    const double * c, double * f, npy_int64 * ist, npy_bool * bst, double * tau, npy_intp k, double * buf)
  {
    const npy_intp n = model.nv;
    double *int_e = f + F_VEC, *lp_y = int_e + n, *last_y = lp_y + n, *last_s = last_y + n, *p_e = last_s + n,
           *p_s = p_e + n, *p_q = p_s + n, *p_qv = p_q + k, *p_qm = p_qv + k, *p_qs = p_qm + k, *mbar = p_qs + k;
    const double *kd = c, *kp = c + n, *fb_kd = c + 2 * n, *fb_kp = c + 3 * n, *limit = c + 4 * n,
                 *cap = c + 5 * n, *fb_s = c + 6 * n, *w = c + 7 * n, *sqrt_w = c + 8 * n, *eta = c + 9 * n;
    const double s_min = eta[5], phi = eta[6], gain = eta[7], sigma = eta[8], eps_max = eta[9],
                 omega = eta[10], enter_time = eta[11], hold_time = eta[12];
    const bool anti_windup = eta[13] != 0, bumpless = eta[14] != 0;  // per member
    double *e = buf, *de = e + n, *S = de + n, *u = S + n, *acc = u + n, *tmp = acc + n, *bound = tmp + n,
           *x = bound + n, *wts = x + k;
    auto joint_bound = [&](double eps) {  // each joint's robust bound: eps, or min(eps, eps_max_j)
      for (npy_intp j = 0; j < n; ++j)
        bound[j] = (flags & CAP) ? np_min(eps, cap[j]) : eps;
    };

    // the velocity filter (LowPass.step), then e = qm - q, de = dqm - v
    const double * vf = v;
    if (flags & FILTER)
    {
      const double g = 1.0 - std::exp(-omega * dt);
      for (npy_intp j = 0; j < n; ++j)
        lp_y[j] = lp_y[j] + g * (v[j] - lp_y[j]);
      vf = lp_y;
    }
    for (npy_intp j = 0; j < n; ++j)
    {
      e[j] = qm[j] - q[j];
      de[j] = dqm[j] - vf[j];
    }
    // the integral and the laws advance by the previous sample's values, unless frozen
    if (dt > 0 && bst[B_FROZEN])
      ist[I_FROZEN] += 1;
    else if (dt > 0)
    {
      adapt_member(W, V, m, s, p_s, p_e, p_q, p_qv, p_qm, p_qs, eta, dt, n, k, n, wts);
      npy_int64 small = 0;  // the width guard
      for (npy_intp j = 0; j < k; ++j)
        small += std::abs(s[j]) < s_min;
      if (small)
      {
        for (npy_intp j = 0; j < k; ++j)
          if (std::abs(s[j]) < s_min)
            s[j] = s[j] < 0 ? -s_min : s_min;
        ist[I_TOTAL] += small;
      }
      ist[I_CLAMPED] = small;
      const double eps = f[F_EPS];
      double rate;  // the eps law at the eps before the step
      if (flags & DEADZONE)
      {
        joint_bound(eps);
        for (npy_intp j = 0; j < n; ++j)
        {
          const double width = ((flags & CAP) && (flags & ADAPTIVE)) ? bound[j] / gain
                               : (flags & FIXED)                     ? phi
                               : (flags & ADAPTIVE)                  ? eps / gain
                                                                     : 0.0;
          tmp[j] = np_max(std::abs(p_s[j]) - width, 0.0);
        }
        rate = eta[4] * (0.0 + pairwise_sum(tmp, n));
      }
      else if (flags & ROBUST)
      {
        for (npy_intp j = 0; j < n; ++j)  // weighted (smnn:weighted): ||D^-1/2 (D S)||_1
          tmp[j] = std::abs((flags & WEIGHTED) ? p_s[j] / sqrt_w[j] : p_s[j]);
        rate = eta[4] * (0.0 + pairwise_sum(tmp, n));
      }
      else
        rate = 0.0;
      if (sigma > 0)
        rate = rate - sigma * eps;
      const double next = eps + dt * rate;
      for (npy_intp j = 0; j < n; ++j)
        int_e[j] += dt * p_e[j];
      f[F_EPS] = (flags & PROJECT) ? np_min(np_max(next, 0.0), eps_max) : next;  // onto [0, eps_max]
    }
    // the law: S (Eq. 2), the network (Eq. 8), U = W Q + Us
    for (npy_intp j = 0; j < n; ++j)
    {
      S[j] = (de[j] + kd[j] * e[j]) + kp[j] * int_e[j];
      if (flags & WEIGHTED)  // the laws see D S
        S[j] = w[j] * S[j];
    }
    rbf_member(W, V, m, s, e, n, k, n, x, p_q, last_y, p_qv, p_qm, p_qs);
    const double eps = f[F_EPS];
    joint_bound(eps);
    for (npy_intp j = 0; j < n; ++j)
    {
      double us;
      if (flags & ADAPTIVE)
        us = np_min(np_max(gain * S[j], -bound[j]), bound[j]);
      else if (flags & FIXED)
        us = bound[j] * np_min(np_max(S[j] / phi, -1.0), 1.0);
      else if (flags & CAP)
        us = bound[j] * np_sign(S[j]);
      else
        us = (flags & ROBUST) ? eps * np_sign(S[j]) : 0.0;
      if (flags & WEIGHTED)  // eps D^-1/2 sgn(S)
        us = us / sqrt_w[j];
      u[j] = last_y[j] + us;
      p_e[j] = e[j];
      p_s[j] = S[j];
      last_s[j] = S[j];
    }
    // the torque map tau = Mbar(q) U (CRBA as pin.crba: LOCAL, made symmetric)
    if (flags & NOMINAL)
    {
      data.M.fill(0.0);
      pinocchio::crba(model, data, CVecMap(q, n), pinocchio::Convention::LOCAL);
      data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
      Eigen::Map<Eigen::MatrixXd>(mbar, n, n) = data.M;  // symmetric: row- and column-major alike
      for (npy_intp i = 0; i < n; ++i)
      {
        double acc_i = 0.0;
        for (npy_intp j = 0; j < n; ++j)
          acc_i += mbar[i * n + j] * u[j];
        tau[i] = acc_i;
      }
    }
    else
      std::copy(u, u + n, tau);
    // whole-vector scaling to the known limit
    double scale = 1.0;
    bool over = false;
    if (flags & LIMIT)
    {
      double ratio = std::abs(tau[0]) / limit[0];
      for (npy_intp j = 1; j < n; ++j)
        ratio = np_max(ratio, std::abs(tau[j]) / limit[j]);
      if (ratio > 1.0)
      {
        over = true;
        for (npy_intp j = 0; j < n; ++j)
          tau[j] = tau[j] / ratio;
        scale = 1.0 / ratio;
      }
    }
    f[F_SCALE] = scale;
    bst[B_FROZEN] = over && anti_windup && scale < 1.0;
    // the saturation fallback (computed torque, Eq. 34, one RNEA pass)
    if (flags & FALLBACK)
    {
      for (npy_intp j = 0; j < n; ++j)
        acc[j] = (ddqm[j] + fb_kd[j] * de[j]) + fb_kp[j] * e[j];
      const Vec & tau_ct = pinocchio::rnea(model, data, CVecMap(q, n), CVecMap(vf, n), CVecMap(acc, n));
      bool ct_saturated = false;
      for (npy_intp j = 0; j < n; ++j)
        ct_saturated = ct_saturated || std::abs(tau_ct[j]) > limit[j];
      bool in_fb = bst[B_IN_FB];
      if (!(ct_saturated || in_fb || over))
        f[F_HELD] = t;
      else
      {
        double s_max, fbs = 1.0;  // max_j |S_j| against fallback_s, or max_j |S_j| / fallback_s_j against 1
        if (flags & FB_PER_JOINT)
        {
          s_max = std::abs(last_s[0]) / fb_s[0];
          for (npy_intp j = 1; j < n; ++j)
            s_max = np_max(s_max, std::abs(last_s[j]) / fb_s[j]);
        }
        else
        {
          s_max = std::abs(last_s[0]);
          for (npy_intp j = 1; j < n; ++j)
            s_max = np_max(s_max, std::abs(last_s[j]));
          fbs = fb_s[0];
        }
        if (ct_saturated)
          f[F_SINCE] = t;
        const bool off = !in_fb;
        const bool trigger = (scale < 1.0 && s_max > fbs) || (ct_saturated && s_max > 0.25 * fbs);
        if (off && !trigger)
          f[F_HELD] = t;
        const bool enter = off && trigger && (t - f[F_HELD] >= enter_time);
        const bool leave = !ct_saturated && (s_max < 0.25 * fbs || t - f[F_SINCE] >= hold_time);
        in_fb = enter || (in_fb && !leave);
        bst[B_IN_FB] = in_fb;
        if (in_fb)
        {
          bst[B_FROZEN] = true;
          for (npy_intp j = 0; j < n; ++j)
            tau[j] = np_min(np_max(tau_ct[j], -limit[j]), limit[j]);
          if (bumpless)  // back-calculate the integral: the law gives the fallback's torque
          {
            if (flags & NOMINAL)
              VecMap(tmp, n) = Eigen::Map<Eigen::MatrixXd>(mbar, n, n).partialPivLu().solve(CVecMap(tau, n));
            else
              std::copy(tau, tau + n, tmp);
            joint_bound(eps);
            for (npy_intp j = 0; j < n; ++j)
            {
              const double b = bound[j] / gain;
              const double s_star = np_min(np_max((tmp[j] - last_y[j]) / gain, -b), b);
              int_e[j] = ((s_star - de[j]) - kd[j] * e[j]) / kp[j];
              last_s[j] = s_star;
            }
          }
        }
      }
    }
    // what log_values reports: the layer width, the fallback flag, the parameters' norms
    f[F_PHI] = (flags & FIXED) ? phi : (flags & ADAPTIVE) ? eps / gain : 0.0;
    f[F_FB] = bst[B_IN_FB] ? 1.0 : 0.0;
    const double * params[4] = {W, V, m, s};
    const npy_intp sizes[4] = {n * k, k * n, k, k};
    for (int p = 0; p < 4; ++p)
    {
      double sq = 0.0;
      for (npy_intp j = 0; j < sizes[p]; ++j)
        sq += params[p][j] * params[p][j];
      f[F_NORMS + p] = std::sqrt(sq);
    }
  }

  // The compiled law (practical_member) of B members at t, dt > 0: the torques (B, n), a new
  // array; their state buffers and networks updated in place. The reference rows are (B, n), or
  // (1, n) when every member follows the same reference. Members are independent: a member's
  // numbers do not depend on the batch it is in.
  bp::object practical_step(
    const bp::object & model_obj, const bp::object & data_obj, double t, double dt, const bp::object & q_in,
    const bp::object & v_in, const bp::tuple & ref, const bp::tuple & net, const bp::object & c_in,
    const bp::object & f_io, const bp::object & i_io, const bp::object & b_io, int flags)
  {
    const Model & model = bp::extract<const Model &>(model_obj);
    Data & data = bp::extract<Data &>(data_obj);
    const npy_intp n = model.nv;
    if (model.nq != n)
      throw std::invalid_argument("practical_step: a Euclidean robot (nq = nv) only");
    const bp::object W_io = net[0], V_io = net[1], m_io = net[2], s_io = net[3];
    const npy_intp b = dim_of(W_io, 0, "W", 3), k = dim_of(W_io, 2, "W", 3);
    double *W = in_place(W_io, {b, n, k}, "W"), *V = in_place(V_io, {b, k, n}, "V"),
           *m = in_place(m_io, {b, k}, "m"), *s = in_place(s_io, {b, k}, "s");
    const npy_intp r = dim_of(ref[1], 0, "qm", 2) == 1 ? 1 : b;  // reference rows: 1 or B
    bp::object q_arr = as_array(q_in, {b, n}, "q", false), v_arr = as_array(v_in, {b, n}, "v", false),
               qm_arr = as_array(ref[1], {r, n}, "qm", false), dqm_arr = as_array(ref[2], {r, n}, "dqm", false),
               ddqm_arr = as_array(ref[3], {r, n}, "ddqm", false),
               c_arr = as_array(c_in, {b, 9 * n + C_SCALARS}, "constants", false);
    const double *q = data_of(q_arr), *v = data_of(v_arr), *qm = data_of(qm_arr), *dqm = data_of(dqm_arr),
                 *ddqm = data_of(ddqm_arr), *c = data_of(c_arr);
    const npy_intp fs = F_VEC + 6 * n + 4 * k + n * n;
    double * f = static_cast<double *>(typed_in_place(f_io, {b, fs}, NPY_DOUBLE, "state"));
    auto * ist = static_cast<npy_int64 *>(typed_in_place(i_io, {b, 3}, NPY_INT64, "int state"));
    auto * bst = static_cast<npy_bool *>(typed_in_place(b_io, {b, 2}, NPY_BOOL, "bool state"));
    bp::object out = new_array({b, n});
    double * tau = data_of(out);
    std::vector<double> buf(8 * n + 2 * k);
    const npy_intp rs = r == 1 ? 0 : n;
    for (npy_intp i = 0; i < b; ++i)
      practical_member(
        model, data, flags, t, dt, q + i * n, v + i * n, qm + i * rs, dqm + i * rs, ddqm + i * rs, W + i * n * k,
        V + i * k * n, m + i * k, s + i * k, c + i * (9 * n + C_SCALARS), f + i * fs, ist + i * 3, bst + i * 2,
        tau + i * n, k, buf.data());
    return out;
  }

  // Computed torque (Eq. 34) of B members of one model, computed_torque's operations in its
  // order: e = qm - q, e' = qm' - v, a = (qm'' + kd e') + kp e, tau = RNEA(q, v, a), (B, n), a new
  // array. q, v are (B, n); the reference rows and the gains are (B, n), or (1, n) when every
  // member shares them. Members are independent: a member's torque does not depend on its batch.
  bp::object ct_step(
    const bp::object & model_obj, const bp::object & data_obj, const bp::object & q_in, const bp::object & v_in,
    const bp::object & qm_in, const bp::object & dqm_in, const bp::object & ddqm_in, const bp::object & kd_in,
    const bp::object & kp_in)
  {
    const Model & model = bp::extract<const Model &>(model_obj);
    Data & data = bp::extract<Data &>(data_obj);
    const npy_intp n = model.nv;
    if (model.nq != n)
      throw std::invalid_argument("ct_step: a Euclidean robot (nq = nv) only");
    const npy_intp b = dim_of(q_in, 0, "q", 2);
    const npy_intp r = dim_of(qm_in, 0, "qm", 2) == 1 ? 1 : b;  // reference rows: 1 or B
    const npy_intp g = dim_of(kd_in, 0, "kd", 2) == 1 ? 1 : b;  // gain rows: 1 or B
    bp::object q_arr = as_array(q_in, {b, n}, "q", false), v_arr = as_array(v_in, {b, n}, "v", false),
               qm_arr = as_array(qm_in, {r, n}, "qm", false), dqm_arr = as_array(dqm_in, {r, n}, "dqm", false),
               ddqm_arr = as_array(ddqm_in, {r, n}, "ddqm", false), kd_arr = as_array(kd_in, {g, n}, "kd", false),
               kp_arr = as_array(kp_in, {g, n}, "kp", false);
    const double *q = data_of(q_arr), *v = data_of(v_arr), *qm = data_of(qm_arr), *dqm = data_of(dqm_arr),
                 *ddqm = data_of(ddqm_arr), *kd = data_of(kd_arr), *kp = data_of(kp_arr);
    bp::object out = new_array({b, n});
    double * tau = data_of(out);
    std::vector<double> acc(n);
    const npy_intp rs = r == 1 ? 0 : n, gs = g == 1 ? 0 : n;
    for (npy_intp i = 0; i < b; ++i)
    {
      const double *qi = q + i * n, *vi = v + i * n, *qmi = qm + i * rs, *dqmi = dqm + i * rs,
                   *ddqmi = ddqm + i * rs, *kdi = kd + i * gs, *kpi = kp + i * gs;
      for (npy_intp j = 0; j < n; ++j)
        acc[j] = (ddqmi[j] + kdi[j] * (dqmi[j] - vi[j])) + kpi[j] * (qmi[j] - qi[j]);
      VecMap(tau + i * n, n) = pinocchio::rnea(model, data, CVecMap(qi, n), CVecMap(vi, n), CVecMap(acc.data(), n));
    }
    return out;
  }

  void translate_invalid(const std::invalid_argument & exc)
  {
    PyErr_SetString(PyExc_ValueError, exc.what());
  }
  void translate_runtime(const std::runtime_error & exc)
  {
    PyErr_SetString(PyExc_RuntimeError, exc.what());
  }

} // namespace

static void * init_numpy()
{
  import_array();
  return nullptr;
}

BOOST_PYTHON_MODULE(_kernels)
{
  init_numpy();
  bp::register_exception_translator<std::invalid_argument>(&translate_invalid);
  bp::register_exception_translator<std::runtime_error>(&translate_runtime);
  bp::class_<Kernel, boost::noncopyable>(
    "Kernel", "RK4 + ABA and CRBA of B members, each with its own pin.Model (kept alive) and Data.",
    bp::init<bp::list>(bp::args("self", "models")))
    .add_property("size", &Kernel::size)
    .def("set_external", &Kernel::set_external)
    .def("configure", &Kernel::configure)
    .def("step", &Kernel::step)
    .def("crba", &Kernel::crba);
  bp::def(
    "rbf_evaluate", &rbf_evaluate, bp::args("W", "V", "m", "s", "e"),
    "B RBF networks at inputs e (B, n_in): (x, Q, y, Q_V, Q_m, Q_S), as smnn_pin.controllers.rbf.evaluate.");
  bp::def(
    "rbf_adapt", &rbf_adapt, bp::args("W", "V", "m", "s", "S", "e", "Q", "Q_V", "Q_m", "Q_S", "eta", "dt"),
    "One explicit Euler step of Eqs. 17-20 of B networks, W, V, m, s updated in place.");
  bp::def(
    "ct_step", &ct_step, bp::args("model", "data", "q", "v", "qm", "dqm", "ddqm", "kd", "kp"),
    "Computed torque (Eq. 34) of B members: the torques (B, nv), as smnn_pin.controllers.computed_torque.");
  bp::def(
    "practical_step", &practical_step,
    bp::args("model", "data", "t", "dt", "q", "v", "ref", "net", "constants", "state", "int_state", "bool_state", "flags"),
    "The SMNN law (PracticalSMNN's) of B members at dt > 0: the torques (B, nv); state updated in place.");
}
