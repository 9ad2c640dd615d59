// The benchmark peer: Bullet 3.24's implicit deformable solver (btDeformableMultiBodyDynamicsWorld
// with btDeformableLinearElasticityForce, its corotated linear model) on the same tet mesh,
// material, masses and time step. Built twice as a shared module, against Bullet's float64 and
// float32 libraries, and loaded with dlopen(RTLD_LOCAL | RTLD_DEEPBIND) so both live in one
// process beside toonfem. Known traps (see issue 2): btDeformableCorotatedForce does not enter the
// implicit solve; CreateFromTetGenData takes file contents with 0-based ids and ignores faces
// (generateBoundaryFaces); masses are set per node; forces are merged across bodies.
#include <btBulletDynamicsCommon.h>

#include <BulletSoftBody/btDeformableBodySolver.h>
#include <BulletSoftBody/btDeformableGravityForce.h>
#include <BulletSoftBody/btDeformableLinearElasticityForce.h>
#include <BulletSoftBody/btDeformableMultiBodyConstraintSolver.h>
#include <BulletSoftBody/btDeformableMultiBodyDynamicsWorld.h>
#include <BulletSoftBody/btSoftBodyHelpers.h>
#include <BulletSoftBody/btSoftBodyRigidBodyCollisionConfiguration.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>

#include "bullet_peer.hpp"

namespace {
/// Bullet's implicit mode runs Newton iterations whose count and tolerance are protected members;
/// one Newton step per time step is the linearly implicit Euler step toonfem takes.
struct PeerSolver : btDeformableBodySolver {
  void one_newton_step() {
    m_maxNewtonIterations = 1;
    m_newtonTolerance = 0;
  }
  int newton_iterations() const { return m_maxNewtonIterations; }
  btScalar newton_tolerance() const { return m_newtonTolerance; }
};
}  // namespace

extern "C" int toonfem_bullet_peer_run(const BulletPeerInput* in, BulletPeerOutput* out) {
  auto config = std::make_unique<btSoftBodyRigidBodyCollisionConfiguration>();
  auto dispatcher = std::make_unique<btCollisionDispatcher>(config.get());
  auto broadphase = std::make_unique<btDbvtBroadphase>();
  auto deformable_solver = std::make_unique<PeerSolver>();
  auto constraint_solver = std::make_unique<btDeformableMultiBodyConstraintSolver>();
  constraint_solver->setDeformableSolver(deformable_solver.get());
  auto world = std::make_unique<btDeformableMultiBodyDynamicsWorld>(dispatcher.get(), broadphase.get(), constraint_solver.get(),
                                                                    config.get(), deformable_solver.get());
  const btVector3 gravity(0, btScalar(-9.81), 0);
  world->setGravity(gravity);
  world->getWorldInfo().m_gravity = gravity;
  world->getWorldInfo().m_sparsesdf.setDefaultVoxelsz(0.25);
  world->getWorldInfo().m_sparsesdf.Reset();

  // Ground: a static box whose top face is y = 0.
  auto ground_shape = std::make_unique<btBoxShape>(btVector3(50, 50, 50));
  btTransform ground_pose;
  ground_pose.setIdentity();
  ground_pose.setOrigin(btVector3(0, -50, 0));
  auto ground_motion = std::make_unique<btDefaultMotionState>(ground_pose);
  btRigidBody::btRigidBodyConstructionInfo info(0, ground_motion.get(), ground_shape.get(), btVector3(0, 0, 0));
  info.m_friction = 0.5;
  auto ground = std::make_unique<btRigidBody>(info);
  world->addRigidBody(ground.get());

  btSoftBody* body = btSoftBodyHelpers::CreateFromTetGenData(world->getWorldInfo(), in->ele_text, nullptr, in->node_text,
                                                             false, true, true);
  if (!body || body->m_nodes.size() != in->num_nodes) return 1;
  world->addSoftBody(body);
  btSoftBodyHelpers::generateBoundaryFaces(body);
  body->translate(btVector3(0, btScalar(in->drop_height), 0));
  for (int i = 0; i < in->num_nodes; ++i) body->setMass(i, btScalar(in->masses[i]));
  body->getCollisionShape()->setMargin(btScalar(0.01));
  body->m_cfg.kKHR = 1;
  body->m_cfg.kCHR = 1;
  body->m_cfg.kDF = 0.5;
  body->m_cfg.collisions = btSoftBody::fCollision::SDF_RD | btSoftBody::fCollision::SDF_RDN;
  body->m_sleepingThreshold = 0;
  body->setActivationState(DISABLE_DEACTIVATION);
  const double E = in->young_modulus, nu = in->poisson_ratio;
  const double mu = E / (2 * (1 + nu)), lambda = E * nu / ((1 + nu) * (1 - 2 * nu));
  btDeformableGravityForce gravity_force(gravity);
  btDeformableLinearElasticityForce elastic(btScalar(mu), btScalar(lambda), btScalar(in->mass_damping),
                                            btScalar(in->stiffness_damping));
  world->addForce(body, &gravity_force);
  world->addForce(body, &elastic);
  world->setImplicit(std::getenv("TOONFEM_PEER_EXPLICIT") == nullptr);
  world->setLineSearch(false);
  // Bullet 3.24 moves nothing in implicit mode without the Baraff–Witkin contact projection (its
  // Lagrange-multiplier contact path leaves the velocity at zero); with it, the body falls at g.
  world->setUseProjection(true);
  if (std::getenv("TOONFEM_PEER_DEBUG"))
    std::fprintf(stderr, "peer: Newton iterations %d tolerance %g\n", deformable_solver->newton_iterations(), double(deformable_solver->newton_tolerance()));
  deformable_solver->one_newton_step();

  if (std::getenv("TOONFEM_PEER_DEBUG")) {
    world->stepSimulation(btScalar(in->time_step), 1, btScalar(in->time_step));
    const btSoftBody::Node& n0 = body->m_nodes[0];
    std::fprintf(stderr, "peer: node0 x %g %g %g v %g %g %g im %g, tetras %d, softbodies %d\n", double(n0.m_x.x()), double(n0.m_x.y()),
                 double(n0.m_x.z()), double(n0.m_v.x()), double(n0.m_v.y()), double(n0.m_v.z()), double(n0.m_im),
                 body->m_tetras.size(), world->getSoftBodyArray().size());
  }
  for (int i = 0; i < in->warmup_steps; ++i) world->stepSimulation(btScalar(in->time_step), 1, btScalar(in->time_step));
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < in->steps; ++i) world->stepSimulation(btScalar(in->time_step), 1, btScalar(in->time_step));
  out->ms_per_step = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count() / in->steps;
  double y = 0;
  bool finite = true;
  for (int i = 0; i < body->m_nodes.size(); ++i) {
    y += double(body->m_nodes[i].m_x.getY());
    finite = finite && std::isfinite(double(body->m_nodes[i].m_x.getY()));
  }
  out->mean_height = y / body->m_nodes.size();
  out->finite = finite;
  world->removeSoftBody(body);
  delete body;
  world->removeRigidBody(ground.get());
  return 0;
}
