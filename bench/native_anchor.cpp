// The native anchor of the benchmarks: Pinocchio's C++ (aba, exp6, log6) and symse3's generated C,
// called from one C++ loop, in one process, on the same inputs. Built and run by
// bench/bench_native.py, which writes the inputs and the generated C, and passes the names of
// the generated functions as macros (EXP_F, LOG_F, FD_F).
//
// usage: native_anchor MODEL INPUTS ROUNDS
//   MODEL: the robot's pinocchio::Model saved by Python (Model.saveToText, see native_model.cpp);
//   INPUTS: int64 n_se3, n_dyn, nq; then doubles: twists (6 n_se3, (omega, v)),
//   poses (16 n_se3, column-major 4x4), q, dq, tau (nq n_dyn each).
// Prints one line per (operation, implementation): nanoseconds per evaluation (median over
// rounds), then one line per operation: the largest difference between the two results.

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>

#include "native_generated.h"

pinocchio::Model load_model(const std::string& path);  // native_model.cpp

#define CAT(a, b) a##b
#define WORK(f) CAT(f, _work)

namespace {

using Clock = std::chrono::steady_clock;
using CFun = int (*)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
using CWork = int (*)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);

// One generated function with its work buffers, called like any C function.
struct Generated {
  CFun f;
  std::vector<const casadi_real*> arg;
  std::vector<casadi_real*> res;
  std::vector<casadi_int> iw;
  std::vector<casadi_real> w;
  Generated(CFun fun, CWork work) : f(fun) {
    casadi_int n_arg, n_res, n_iw, n_w;
    work(&n_arg, &n_res, &n_iw, &n_w);
    arg.resize(n_arg);
    res.resize(n_res);
    iw.resize(n_iw + 1);
    w.resize(n_w + 1);
  }
  void operator()(std::initializer_list<const double*> in, double* out) {
    std::copy(in.begin(), in.end(), arg.begin());
    res[0] = out;
    f(arg.data(), res.data(), iw.data(), w.data(), 0);
  }
};

// Seconds per evaluation of `body(i)` over i < n: median over `rounds` passes, after 0.2 s of
// untimed passes (page faults of fresh buffers, CPU clock ramp).
double median_per_eval(int n, int rounds, const std::function<void(int)>& body) {
  for (auto end = Clock::now() + std::chrono::milliseconds(200); Clock::now() < end;)
    for (int i = 0; i < n; ++i) body(i);
  std::vector<double> t(rounds);
  for (int r = 0; r < rounds; ++r) {
    auto t0 = Clock::now();
    for (int i = 0; i < n; ++i) body(i);
    t[r] = std::chrono::duration<double>(Clock::now() - t0).count() / n;
  }
  std::nth_element(t.begin(), t.begin() + rounds / 2, t.end());
  return t[rounds / 2];
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s MODEL INPUTS ROUNDS\n", argv[0]);
    return 2;
  }
  const int rounds = std::stoi(argv[3]);
  std::ifstream in(argv[2], std::ios::binary);
  std::int64_t counts[3];
  in.read(reinterpret_cast<char*>(counts), sizeof counts);
  const int n_se3 = int(counts[0]), n_dyn = int(counts[1]), nq = int(counts[2]);
  auto doubles = [&in](std::size_t n) {
    std::vector<double> v(n);
    in.read(reinterpret_cast<char*>(v.data()), std::streamsize(n * sizeof(double)));
    return v;
  };
  const auto xi = doubles(6 * n_se3), poses = doubles(16 * n_se3);
  const auto q = doubles(nq * n_dyn), dq = doubles(nq * n_dyn), tau = doubles(nq * n_dyn);
  if (!in) {
    std::fprintf(stderr, "short input file %s\n", argv[2]);
    return 2;
  }

  const pinocchio::Model model = load_model(argv[1]);
  pinocchio::Data data(model);

  // Pinocchio's own types as input: Motion (v, omega) and SE3, built before timing.
  std::vector<pinocchio::Motion> motions;
  std::vector<pinocchio::SE3> frames;
  for (int i = 0; i < n_se3; ++i) {
    const double* x = &xi[6 * i];
    motions.emplace_back(Eigen::Vector3d(x[3], x[4], x[5]), Eigen::Vector3d(x[0], x[1], x[2]));
    Eigen::Map<const Eigen::Matrix4d> g(&poses[16 * i]);
    frames.emplace_back(Eigen::Matrix3d(g.topLeftCorner<3, 3>()), Eigen::Vector3d(g.col(3).head<3>()));
  }
  Generated exp_c(EXP_F, WORK(EXP_F)), log_c(LOG_F, WORK(LOG_F)), fd_c(FD_F, WORK(FD_F));
  std::vector<double> out16(16 * n_se3), out6(6 * n_se3), ddq(nq * n_dyn);
  std::vector<pinocchio::SE3> pin_exp(n_se3);
  std::vector<pinocchio::Motion> pin_log(n_se3);
  Eigen::MatrixXd pin_ddq(nq, n_dyn);
  using Vec = Eigen::Map<const Eigen::VectorXd>;

  std::printf("exp\tgenerated C\t%.4f\n", 1e9 * median_per_eval(n_se3, rounds, [&](int i) {
                exp_c({&xi[6 * i]}, &out16[16 * i]);
              }));
  std::printf("exp\tpinocchio::exp6\t%.4f\n", 1e9 * median_per_eval(n_se3, rounds, [&](int i) {
                pin_exp[i] = pinocchio::exp6(motions[i]);
              }));
  std::printf("log\tgenerated C\t%.4f\n", 1e9 * median_per_eval(n_se3, rounds, [&](int i) {
                log_c({&poses[16 * i]}, &out6[6 * i]);
              }));
  std::printf("log\tpinocchio::log6\t%.4f\n", 1e9 * median_per_eval(n_se3, rounds, [&](int i) {
                pin_log[i] = pinocchio::log6(frames[i]);
              }));
  std::printf("aba\tgenerated C\t%.4f\n", 1e9 * median_per_eval(n_dyn, rounds, [&](int i) {
                fd_c({&q[nq * i], &dq[nq * i], &tau[nq * i]}, &ddq[nq * i]);
              }));
  std::printf("aba\tpinocchio::aba\t%.4f\n", 1e9 * median_per_eval(n_dyn, rounds, [&](int i) {
                pin_ddq.col(i) = pinocchio::aba(model, data, Vec(&q[nq * i], nq),
                                                Vec(&dq[nq * i], nq), Vec(&tau[nq * i], nq));
              }));

  // the two sides computed the same thing
  double d_exp = 0, d_log = 0, d_aba = 0;
  for (int i = 0; i < n_se3; ++i) {
    Eigen::Map<const Eigen::Matrix4d> g(&out16[16 * i]);
    d_exp = std::max(d_exp, (g - pin_exp[i].toHomogeneousMatrix()).cwiseAbs().maxCoeff());
    Eigen::Map<const Eigen::Matrix<double, 6, 1>> x(&out6[6 * i]);
    d_log = std::max({d_log, (x.head<3>() - pin_log[i].angular()).cwiseAbs().maxCoeff(),
                      (x.tail<3>() - pin_log[i].linear()).cwiseAbs().maxCoeff()});
  }
  for (int i = 0; i < n_dyn; ++i)
    d_aba = std::max(d_aba, (Vec(&ddq[nq * i], nq) - pin_ddq.col(i)).cwiseAbs().maxCoeff() /
                                std::max(1.0, pin_ddq.col(i).cwiseAbs().maxCoeff()));
  std::printf("exp\tmax difference\t%.3e\nlog\tmax difference\t%.3e\naba\tmax rel. difference\t%.3e\n",
              d_exp, d_log, d_aba);
  return 0;
}
