// The C interface between the benchmark and the Bullet peer modules (one per precision).
#pragma once

extern "C" {

struct BulletPeerInput {
  const char* node_text;   ///< TetGen .node contents, 0-based
  const char* ele_text;    ///< TetGen .ele contents, 0-based
  const double* masses;    ///< lumped ρV/4 per node, kg
  int num_nodes;
  double young_modulus, poisson_ratio, mass_damping, stiffness_damping;
  double time_step;
  double drop_height;      ///< m, added to the mesh's y
  int warmup_steps, steps;
};

struct BulletPeerOutput {
  double ms_per_step = 0;
  double mean_height = 0;  ///< mean node y at the end, m (a sanity check that it ran)
  bool finite = false;
};

using BulletPeerRun = int (*)(const BulletPeerInput*, BulletPeerOutput*);
int toonfem_bullet_peer_run(const BulletPeerInput* in, BulletPeerOutput* out);
}
