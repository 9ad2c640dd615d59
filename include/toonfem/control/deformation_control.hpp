// Deformation control (DESIGN §3, paper §4.1): the total strain is split into elastic strain and
// a control strain chosen by the user, (9) ξt = ξe + ξc. The control strain enters the dynamics
// as control forces (15)(16) fc,e = Re V Beᵀ E ξc,e added to the right-hand side, which move the
// body's equilibrium to the controlled shape while it stays fully elastic around it.
//
// Control strains are per element, in the element's rest frame, in Voigt form with engineering
// shears (like every strain here). An empty control means none: the step is then exactly plain FEM.
#pragma once

#include <vector>

#include "toonfem/fem/rest_model.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

class DeformableSolver;

/// (10) From an affine map T (the same for all elements): polar T = R U, ξc = ½(U + Uᵀ) − I.
Vec6 control_strain_from_affine(const Mat3& T);

/// (11)–(14) From target node positions x̂ = X + W(X) (3N): per element Fe = Me(x̂) Me(X)⁻¹,
/// polar Fe = Re Ue, ξc,e = ½(Ue + Ueᵀ) − I.
std::vector<Vec6> control_strain_from_targets(const RestModel& rest, const VecX& targets);

/// A world-space stretch S (symmetric) brought into an element's rest frame: ξc = sym(Rᵀ S R) − I.
Vec6 control_strain_from_world_stretch(const Mat3& S, const Mat3& R);

/// (15)(16) Adds fc,e = Re (V Beᵀ E) ξc,e for every element to f (3N), with the solver's current
/// element rotations (Rg for every element under GRS). xi holds one strain per element, or one
/// for all. The forces of each element sum to zero.
void add_control_forces(const RestModel& rest, const DeformableSolver& solver, const std::vector<Vec6>& xi, VecX& f);

/// Removes the net torque about the centre of mass of x from f by mass-proportional forces
/// mᵢ (ω × rᵢ) (they add no net force and deform nothing): the momentum correction that keeps
/// control forces from spinning a free body.
void remove_net_torque(const VecX& mass, const VecX& x, VecX& f);

}  // namespace toonfem
