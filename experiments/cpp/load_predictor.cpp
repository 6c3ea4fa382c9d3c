// Load neurofuzzy's exported TorchScript predictor from C++ (libtorch) and roll it out from the commands.
//
//   build: see experiments/cpp/build.sh (uses the libtorch inside the installed torch wheel)
//   run:   ./load_predictor out/run/predictor.ts
//
// The predictor takes the commands [delta_r, delta_s, n] (rad, rad, rpm); its actuators (saturation, lags) are
// inside it. x0 here holds the 12 vehicle states only, so the actuators start at the first command (a vehicle
// trimmed on it); the rollout returns every model state: the 12 vehicle states, then the actuator positions.
#include <torch/script.h>

#include <iostream>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: load_predictor PREDICTOR.ts\n";
    return 2;
  }
  torch::jit::script::Module m = torch::jit::load(argv[1]);
  const auto nominal = m.attr("fuzzy_nominal").toTensor();  // (p_dim,), the model's dtype
  const int64_t n_states = static_cast<int64_t>(m.attr("state_names").toList().size());  // 15: 12 + actuators
  const int64_t horizon = 10, batch = 2;
  auto opts = torch::TensorOptions().dtype(nominal.dtype());
  auto x0 = torch::zeros({batch, 12}, opts);            // the vehicle states [x, y, z, phi, ..., r]
  x0.index_put_({torch::indexing::Slice(), 2}, 10.0);   // depth z = 10 m
  x0.index_put_({torch::indexing::Slice(), 6}, 1.3);    // surge u = 1.3 m/s
  auto u = torch::zeros({batch, horizon, 3}, opts);     // the commands
  u.index_put_({"...", 2}, 1000.0);                     // propeller 1000 rpm, fins at zero
  auto p = nominal.unsqueeze(0).expand({batch, nominal.size(0)}).contiguous();
  torch::NoGradGuard no_grad;
  auto traj = m.get_method("rollout")({x0, u, p}).toTensor();  // (batch, horizon + 1, n_states)
  std::cout << "rules " << m.attr("rules").toInt() << ", dt " << m.attr("dt").toDouble() << " s, states "
            << n_states << ", rollout " << traj.sizes() << ", final depth "
            << traj.index({0, horizon, 2}).item<double>() << " m, final propeller "
            << traj.index({0, horizon, n_states - 1}).item<double>() << " rpm\n";
  return 0;
}
