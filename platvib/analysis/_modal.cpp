// Optional compiled kernel of platvib.analysis.modes: the straight line of one modal solve.
//
// Linear algebra only, the same steps as the Python path of modes._solve (which stays the
// reference and the fallback; tests compare the two to 1e-12):
//   1. K phi = w2 M phi by LAPACK dsygvd (scipy's own, through its cython_lapack capsule:
//      the same routine, arguments and workspace as scipy.linalg.lapack.dsygvd);
//   2. each shape's largest component (the first on ties) positive;
//   3. ct = phi^T C phi (BLAS dgemm, scipy's, as numpy's matmul) and the scaled modal first-order matrix [[0, Omega], [-Omega, -ct]];
//   4. its eigenvalues by Eigen's real Schur decomposition (Eigen::EigenSolver, no vectors,
//      as eigenpy's EigenSolver);
//   5. the upper member of each pair ordered by ascending Im, then |lambda|.
// Whenever the common case does not hold (a failed solve, w2[0] <= 0, a spectrum wider than
// `spread`, a root within `rtol` of the real axis, a non-finite value) it returns None and
// the caller takes the Python path, which handles every other case. The thresholds are
// passed in by the caller (one home each: conditioning.FAST_SPREAD, statespace.NEAR_REAL_RTOL).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <complex>
#include <numeric>
#include <stdexcept>
#include <vector>

namespace py = pybind11;

using Sygvd = void (*)(int *, char *, char *, int *, double *, int *, double *, int *, double *,
                       double *, int *, int *, int *, int *);
using MatC = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Mat = Eigen::MatrixXd;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

using Gemm = void (*)(char *, char *, int *, int *, int *, double *, double *, int *, double *,
                      int *, double *, double *, int *);

static Sygvd g_sygvd = nullptr;
static Gemm g_gemm = nullptr;

static void set_lapack(py::capsule sygvd, py::capsule gemm) {
    g_sygvd = reinterpret_cast<Sygvd>(sygvd.get_pointer());
    g_gemm = reinterpret_cast<Gemm>(gemm.get_pointer());
}

static Eigen::Map<const MatC> square(const Array &a, py::ssize_t n, const char *name) {
    if (a.ndim() != 2 || a.shape(0) != n || a.shape(1) != n)
        throw std::invalid_argument(std::string(name) + " must be a square matrix like m");
    return Eigen::Map<const MatC>(a.data(), n, n);
}

// (omega, phi, lam, damped_hz, zeta), or None outside the common case.
static py::object solve(const Array &m_in, const Array &k_in, const Array &c_in, double spread,
                        double rtol) {
    if (g_sygvd == nullptr) throw std::runtime_error("set_lapack was not called");
    if (m_in.ndim() != 2) throw std::invalid_argument("m must be a square matrix");
    const py::ssize_t nn = m_in.shape(0);
    if (nn == 0) return py::none();
    auto m = square(m_in, nn, "m"), k = square(k_in, nn, "k"), c = square(c_in, nn, "c");
    int n = static_cast<int>(nn), itype = 1, info = 0;
    char jobz = 'V', uplo = 'L';
    // scipy's default workspace for jobz = 'V' (flapack_sym.pyf.src)
    int lwork = 1 + 6 * n + 2 * n * n, liwork = 3 + 5 * n;
    // per-thread buffers, reused while the size stays (no allocation per call)
    thread_local Mat a, b, cc, tmp, ct, big;
    thread_local Eigen::VectorXd w2;
    thread_local std::vector<double> work;
    thread_local std::vector<int> iwork;
    thread_local Eigen::EigenSolver<Mat> solver;
    a = k;  // column-major copies, as f2py passes them
    b = m;
    w2.resize(n);
    work.resize(lwork);
    iwork.resize(liwork);
    g_sygvd(&itype, &jobz, &uplo, &n, a.data(), &n, b.data(), &n, w2.data(), work.data(), &lwork,
            iwork.data(), &liwork, &info);
    if (info != 0 || !(w2[0] > 0) || w2[n - 1] > spread * w2[0]) return py::none();
    for (int j = 0; j < n; ++j) {  // the largest component positive (numpy argmax: the first)
        int idx = 0;
        double best = std::abs(a(0, j));
        for (int i = 1; i < n; ++i) {
            double v = std::abs(a(i, j));
            if (v > best) best = v, idx = i;
        }
        a.col(j) *= std::copysign(1.0, a(idx, j));
    }
    // ct = (phi^T C) phi by BLAS dgemm, as numpy's matmul computes it (same rounding)
    cc = c;
    tmp.resize(n, n);
    ct.resize(n, n);
    char tr = 'T', no = 'N';
    double one = 1.0, zero = 0.0;
    g_gemm(&tr, &no, &n, &n, &n, &one, a.data(), &n, cc.data(), &n, &zero, tmp.data(), &n);
    g_gemm(&no, &no, &n, &n, &n, &one, tmp.data(), &n, a.data(), &n, &zero, ct.data(), &n);
    big.setZero(2 * n, 2 * n);
    for (int i = 0; i < n; ++i) {
        double w = std::sqrt(w2[i]);
        big(i, n + i) = w;
        big(n + i, i) = -w;
    }
    big.bottomRightCorner(n, n) = -ct;
    solver.compute(big, false);
    if (solver.info() != Eigen::Success) return py::none();
    const auto &lam = solver.eigenvalues();
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    std::vector<double> mag(n);
    for (int i = 0; i < n; ++i) mag[i] = std::abs(lam[2 * i]);  // the upper member comes first
    std::stable_sort(order.begin(), order.end(), [&](int x, int y) {
        double ix = lam[2 * x].imag(), iy = lam[2 * y].imag();
        return ix < iy || (ix == iy && mag[x] < mag[y]);
    });
    double lo = mag[0], hi = mag[0];
    for (int i = 0; i < n; ++i) {
        double ratio = lam[2 * i].imag() / mag[i];
        if (!std::isfinite(ratio) || !std::isfinite(mag[i]) || !(ratio > rtol)) return py::none();
        lo = std::min(lo, mag[i]);
        hi = std::max(hi, mag[i]);
    }
    if (!(lo * spread >= hi)) return py::none();
    py::array_t<double> omega(n), hz(n), zeta(n);
    py::array_t<std::complex<double>> up(n);
    py::array_t<double, py::array::f_style> phi({n, n});
    double *po = omega.mutable_data(), *ph = hz.mutable_data(), *pz = zeta.mutable_data();
    std::complex<double> *pl = up.mutable_data();
    const double two_pi = 2.0 * M_PI;
    for (int i = 0; i < n; ++i) {
        int j = order[i];
        po[i] = std::sqrt(w2[i]);
        pl[i] = lam[2 * j];
        ph[i] = pl[i].imag() / two_pi;
        pz[i] = -(pl[i].real() / mag[j]);
    }
    std::copy(a.data(), a.data() + n * n, phi.mutable_data());
    return py::make_tuple(omega, phi, up, hz, zeta);
}

PYBIND11_MODULE(_modal, mod) {
    mod.doc() = "Compiled straight line of platvib.analysis.modes (optional; linear algebra only)";
    mod.def("set_lapack", &set_lapack, py::arg("sygvd"), py::arg("gemm"),
            "Give the kernel scipy's LAPACK dsygvd and BLAS dgemm (cython_lapack/blas capsules).");
    mod.def("solve", &solve, py::arg("m"), py::arg("k"), py::arg("c"), py::arg("spread"),
            py::arg("rtol"),
            "(omega, phi, lam, damped_hz, zeta) of the common case, or None (see the source).");
}
