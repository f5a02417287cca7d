// The network adjustment's least-squares problem solved by Ceres Solver:
// the comparator of bench/ceres_bench.py (issue 17). It reads the problem
// metronet-core poses (network::problem, written as text by
// bench/ceres_bench.py): the same start, held coordinates, rows, values and
// standard deviations; it models the same observation equations
// (rust/core/src/network/model.rs) with analytic Jacobians:
//
//   x = R^T (X - t) / s,  hz = atan2(y, x), v = atan2(hypot(x, y), z), sd = |x|
//   not levelled: R = exp([w]x) R0, w a rotation vector (3 unknowns)
//   levelled:     R = V(t) Rz(kappa), V the local vertical on the sphere
//
// Usage: network PROBLEM.txt SOLUTION.txt LINEAR_SOLVER THREADS FUNCTION_TOLERANCE RADIUS
// (function tolerance 1e-6 is Ceres's default; the parameter and gradient
// tolerances are its defaults, or tighter with it; RADIUS the initial trust
// region radius of Levenberg-Marquardt, 1e4 Ceres's default, 1e16 close to
// Gauss-Newton). Prints one JSON line: the solve's wall
// time, Ceres's iterations, the cost.
#include <ceres/ceres.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;

namespace {

Mat3 skew(const Vec3& v) {
  Mat3 m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

Mat3 rot_x(double a) { return Eigen::AngleAxisd(a, Vec3::UnitX()).toRotationMatrix(); }
Mat3 rot_y(double a) { return Eigen::AngleAxisd(a, Vec3::UnitY()).toRotationMatrix(); }
Mat3 rot_z(double a) { return Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix(); }

Mat3 exp_so3(const Vec3& w) {
  double theta = w.norm();
  if (theta < 1e-300) return Mat3::Identity();
  return Eigen::AngleAxisd(theta, w / theta).toRotationMatrix();
}

// The left Jacobian of SO(3): exp([w + d]) = exp([J_l(w) d]) exp([w]).
Mat3 left_jacobian(const Vec3& w) {
  double theta = w.norm();
  Mat3 k = skew(w);
  if (theta < 1e-8) return Mat3::Identity() + 0.5 * k;
  double t2 = theta * theta;
  return Mat3::Identity() + (1 - std::cos(theta)) / t2 * k +
         (theta - std::sin(theta)) / (t2 * theta) * k * k;
}

// V(t) and dV^T/dt_j (model.rs `vertical`); the identity when flat.
void vertical(const Vec3& t, double radius, Mat3* v, Mat3 dvt[3]) {
  if (radius == 0) {
    *v = Mat3::Identity();
    for (int j = 0; j < 3; ++j) dvt[j].setZero();
    return;
  }
  Vec3 p = t - Vec3(0, 0, -radius);
  double rho2 = p.squaredNorm();
  double h2 = p.x() * p.x() + p.z() * p.z();
  double h = std::sqrt(h2);
  double beta = std::atan2(p.x(), p.z());
  double alpha = std::asin(-p.y() / std::sqrt(rho2));
  *v = rot_y(beta) * rot_x(alpha);
  Mat3 rxt = rot_x(-alpha), ryt = rot_y(-beta);
  Mat3 dvt_dalpha = -skew(Vec3::UnitX()) * rxt * ryt;
  Mat3 dvt_dbeta = -rxt * skew(Vec3::UnitY()) * ryt;
  Vec3 dbeta = Vec3(p.z(), 0, -p.x()) / h2;
  Vec3 dalpha = -(Vec3::UnitY() * rho2 - p * p.y()) / (rho2 * h);
  for (int j = 0; j < 3; ++j) dvt[j] = dvt_dalpha * dalpha[j] + dvt_dbeta * dbeta[j];
}

enum Component { HZ, V, SD, X, Y, Z };

Component component(const std::string& c) {
  const char* names[] = {"hz", "v", "sd", "x", "y", "z"};
  for (int i = 0; i < 6; ++i)
    if (c == names[i]) return Component(i);
  throw std::runtime_error("unknown component " + c);
}

// The components of one reading of a station: parameter blocks t (3), the
// rotation (3: w, or 1: kappa), the point (3).
class Reading : public ceres::CostFunction {
 public:
  Reading(bool levelled, const Mat3& r0, double radius, std::vector<Component> c,
          std::vector<double> value, std::vector<double> sigma)
      : levelled_(levelled), r0_(r0), radius_(radius), c_(c), value_(value), sigma_(sigma) {
    set_num_residuals(int(c.size()));
    mutable_parameter_block_sizes()->assign({3, levelled ? 1 : 3, 3});
  }

  bool Evaluate(double const* const* p, double* residual, double** jac) const override {
    Vec3 t(p[0]), point(p[2]);
    Vec3 d = point - t;
    Mat3 rt;
    Eigen::Matrix<double, 3, 3> dt;  // dx/dt
    Eigen::Matrix<double, 3, 3> drot;  // dx/dw (levelled: first column dx/dkappa)
    Vec3 x;
    if (levelled_) {
      Mat3 v, dvt[3];
      vertical(t, radius_, &v, dvt);
      Mat3 rzt = rot_z(p[1][0]).transpose();
      rt = rzt * v.transpose();
      x = rt * d;
      dt = -rt;
      for (int j = 0; j < 3; ++j) dt.col(j) += rzt * dvt[j] * d;
      drot.setZero();
      drot.col(0) = Vec3(x.y(), -x.x(), 0);
    } else {
      Vec3 w(p[1]);
      rt = (exp_so3(w) * r0_).transpose();
      x = rt * d;
      dt = -rt;
      drot = rt * skew(d) * left_jacobian(w);
    }
    for (size_t i = 0; i < c_.size(); ++i) {
      double predicted;
      Eigen::RowVector3d g;
      double h2 = x.x() * x.x() + x.y() * x.y(), h = std::sqrt(h2), r2 = x.squaredNorm();
      switch (c_[i]) {
        case HZ:
          predicted = std::atan2(x.y(), x.x());
          g << -x.y() / h2, x.x() / h2, 0;
          break;
        case V:
          predicted = std::atan2(h, x.z());
          g << x.x() * x.z() / (r2 * h), x.y() * x.z() / (r2 * h), -h / r2;
          break;
        case SD:
          predicted = std::sqrt(r2);
          g = x.transpose() / predicted;
          break;
        default:
          predicted = x[c_[i] - X];
          g.setZero();
          g[c_[i] - X] = 1;
      }
      double r = value_[i] - predicted;
      if (c_[i] == HZ) r -= 2 * M_PI * std::floor((r + M_PI) / (2 * M_PI));
      residual[i] = r / sigma_[i];
      // d residual = -g dx / sigma
      if (jac) {
        double f = -1.0 / sigma_[i];
        if (jac[0]) Eigen::Map<Eigen::RowVector3d>(jac[0] + 3 * i) = f * g * dt;
        if (jac[1]) {
          if (levelled_)
            jac[1][i] = f * g.dot(drot.col(0));
          else
            Eigen::Map<Eigen::RowVector3d>(jac[1] + 3 * i) = f * g * drot;
        }
        if (jac[2]) Eigen::Map<Eigen::RowVector3d>(jac[2] + 3 * i) = f * g * rt;
      }
    }
    return true;
  }

 private:
  bool levelled_;
  Mat3 r0_;
  double radius_;
  std::vector<Component> c_;
  std::vector<double> value_, sigma_;
};

// A scale bar's length between two points.
class Bar : public ceres::SizedCostFunction<1, 3, 3> {
 public:
  Bar(double length, double sigma) : length_(length), sigma_(sigma) {}
  bool Evaluate(double const* const* p, double* residual, double** jac) const override {
    Vec3 d = Vec3(p[1]) - Vec3(p[0]);
    double len = d.norm();
    residual[0] = (length_ - len) / sigma_;
    Vec3 u = d / len / sigma_;
    if (jac && jac[0]) Eigen::Map<Vec3>{jac[0]} = u;
    if (jac && jac[1]) Eigen::Map<Vec3>{jac[1]} = -u;
    return true;
  }

 private:
  double length_, sigma_;
};

// A weighted control coordinate.
class Control : public ceres::SizedCostFunction<1, 3> {
 public:
  Control(int axis, double value, double sigma) : axis_(axis), value_(value), sigma_(sigma) {}
  bool Evaluate(double const* const* p, double* residual, double** jac) const override {
    residual[0] = (value_ - p[0][axis_]) / sigma_;
    if (jac && jac[0]) {
      Eigen::Map<Vec3>(jac[0]).setZero();
      jac[0][axis_] = -1 / sigma_;
    }
    return true;
  }

 private:
  int axis_;
  double value_, sigma_;
};

ceres::LinearSolverType linear_solver(const std::string& name) {
  ceres::LinearSolverType t;
  if (!ceres::StringToLinearSolverType(name, &t)) throw std::runtime_error("unknown solver " + name);
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 7) {
    std::cerr << "usage: network PROBLEM.txt SOLUTION.txt LINEAR_SOLVER THREADS FUNCTION_TOLERANCE "
                 "RADIUS\n";
    return 2;
  }
  std::ifstream in(argv[1]);
  std::string word;
  double radius;
  size_t n;
  in >> word >> radius;  // earth R
  in >> word >> n;       // points N: x y z held_x held_y held_z
  std::vector<double> points(3 * n);
  std::vector<std::vector<int>> held(n);
  for (size_t i = 0; i < n; ++i) {
    int h;
    in >> points[3 * i] >> points[3 * i + 1] >> points[3 * i + 2];
    for (int a = 0; a < 3; ++a)
      if (in >> h, h) held[i].push_back(a);
  }
  in >> word >> n;  // stations N: levelled t(3) kappa rotation(9, row by row)
  std::vector<int> levelled(n);
  std::vector<double> t(3 * n), rot(3 * n, 0.0);
  std::vector<Mat3> r0(n);
  for (size_t s = 0; s < n; ++s) {
    double kappa;
    in >> levelled[s] >> t[3 * s] >> t[3 * s + 1] >> t[3 * s + 2] >> kappa;
    for (int i = 0; i < 9; ++i) in >> r0[s](i / 3, i % 3);
    rot[3 * s] = levelled[s] ? kappa : 0.0;
  }
  in >> word >> n;  // rows N: kind a b component value sigma
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  std::string kind, comp, last_kind;
  long a, b, last_a = -1, last_b = -1;
  double value, sigma;
  std::vector<Component> cs;
  std::vector<double> vs, ss;
  auto flush = [&]() {
    if (cs.empty()) return;
    problem.AddResidualBlock(
        new Reading(levelled[last_a], r0[last_a], radius, cs, vs, ss), nullptr,
        {&t[3 * last_a], &rot[3 * last_a], &points[3 * last_b]});
    cs.clear(), vs.clear(), ss.clear();
  };
  for (size_t r = 0; r < n; ++r) {
    in >> kind >> a >> b >> comp >> value >> sigma;
    if (kind != "reading" || a != last_a || b != last_b) flush();
    if (kind == "reading") {
      cs.push_back(component(comp)), vs.push_back(value), ss.push_back(sigma);
      last_a = a, last_b = b;
    } else if (kind == "bar") {
      problem.AddResidualBlock(new Bar(value, sigma), nullptr, &points[3 * a], &points[3 * b]);
      last_a = last_b = -1;
    } else if (kind == "control") {
      problem.AddResidualBlock(new Control(int(component(comp)) - X, value, sigma), nullptr,
                               &points[3 * a]);
      last_a = last_b = -1;
    } else {
      std::cerr << "network: row kind " << kind << " is not modelled here\n";
      return 2;
    }
  }
  flush();
  if (!in) {
    std::cerr << "network: cannot read " << argv[1] << "\n";
    return 2;
  }
  for (size_t i = 0; i < held.size(); ++i) {
    double* p = &points[3 * i];
    if (!problem.HasParameterBlock(p)) continue;
    if (held[i].size() == 3)
      problem.SetParameterBlockConstant(p);
    else if (!held[i].empty())
      problem.SetManifold(p, new ceres::SubsetManifold(3, held[i]));
  }
  ceres::Solver::Options options;
  options.linear_solver_type = linear_solver(argv[3]);
  options.num_threads = std::stoi(argv[4]);
  options.max_num_iterations = 200;
  options.function_tolerance = std::stod(argv[5]);
  options.initial_trust_region_radius = std::stod(argv[6]);
  options.max_trust_region_radius = std::max(options.max_trust_region_radius, 1e3 * std::stod(argv[6]));
  options.parameter_tolerance = std::min(1e-8, options.function_tolerance);
  options.gradient_tolerance = std::min(1e-10, 1e-4 * options.function_tolerance);
  options.minimizer_progress_to_stdout = std::getenv("CERES_PROGRESS") != nullptr;
  ceres::Solver::Summary summary;
  auto start = std::chrono::steady_clock::now();
  ceres::Solve(options, &problem, &summary);
  double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  FILE* out = std::fopen(argv[2], "w");
  for (size_t i = 0; i < points.size(); i += 3)
    std::fprintf(out, "%.17g %.17g %.17g\n", points[i], points[i + 1], points[i + 2]);
  std::fclose(out);
  std::printf(
      "{\"solver\": \"%s\", \"seconds\": %.6f, \"iterations\": %d, \"successful\": %d, "
      "\"cost\": %.17g, \"usable\": %s, \"termination\": \"%s\"}\n",
      argv[3], wall, int(summary.iterations.size()) - 1, summary.num_successful_steps,
      2 * summary.final_cost, summary.IsSolutionUsable() ? "true" : "false",
      ceres::TerminationTypeToString(summary.termination_type));
  return 0;
}
