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
      // x = V e and y = W Q summed in index order, one accumulator per output (vectorisable)
      double * __restrict xb = px + bi * k;
      std::fill(xb, xb + k, 0.0);
      for (npy_intp l = 0; l < ni; ++l)
        for (npy_intp j = 0; j < k; ++j)
          xb[j] += pv[(bi * k + j) * ni + l] * pe[bi * ni + l];
      for (npy_intp j = 0; j < k; ++j)
      {
        const npy_intp o = bi * k + j;
        const double d = px[o] - pm[o];
        const double inv_s2 = 1.0 / (ps[o] * ps[o]);
        double arg = -d;
        arg *= d;
        arg *= inv_s2;
        pq[o] = std::exp(arg);  // Eq. 8: Q_j = exp(-(x_j - m_j)^2 / s_j^2)
        double g = 2.0 * d;
        g *= inv_s2;
        g *= pq[o];
        pqv[o] = -g;
        pqm[o] = g;
        pqs[o] = (g * d) / ps[o];
      }
      double * __restrict yb = py + bi * no;
      std::fill(yb, yb + no, 0.0);
      for (npy_intp j = 0; j < k; ++j)
        for (npy_intp i = 0; i < no; ++i)
          yb[i] += pw[(bi * no + i) * k + j] * pq[bi * k + j];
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
      const double *Sb = pS + bi * no, *eb = pe + bi * ni, *et = peta + bi * 5;
      double * Wb = pw + bi * no * k;
      std::fill(wts.begin(), wts.end(), 0.0);  // W^T S at the W before the step, in index order
      for (npy_intp i = 0; i < no; ++i)
        for (npy_intp j = 0; j < k; ++j)
          wts[j] += Wb[i * k + j] * Sb[i];
      for (npy_intp i = 0; i < no; ++i)  // Eq. 17
        for (npy_intp j = 0; j < k; ++j)
          Wb[i * k + j] += dt * (et[0] * (Sb[i] * pq[bi * k + j]));
      for (npy_intp j = 0; j < k; ++j)
      {
        const npy_intp o = bi * k + j;
        const double gv = pqv[o] * wts[j];
        double * Vr = pv + o * ni;
        for (npy_intp l = 0; l < ni; ++l)  // Eq. 18
          Vr[l] += dt * (et[1] * (gv * eb[l]));
        pm[o] += dt * (et[2] * (pqm[o] * wts[j]));  // Eq. 19
        ps[o] += dt * (et[3] * (pqs[o] * wts[j]));  // Eq. 20
      }
    }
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
}
