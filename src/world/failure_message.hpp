// The words of a failed step's status that the world builds from a body's material and step.
#pragma once

#include <cstdio>
#include <string>

#include "toonfem/fem/material.hpp"

namespace toonfem::detail {

/// Why a body's solver could not be prepared for step h: the solver's reason, with the material's
/// Young's modulus and density and the step. A factorisation that finds its matrix not positive
/// definite has lost, in double precision, the mass against the stiffness: then it also asks
/// whether the body is too stiff or too light for the step.
inline std::string solver_setup_failure(const Material& m, Real h, const std::string& reason) {
  char numbers[160];
  std::snprintf(numbers, sizeof numbers, "young_modulus %.3g Pa, density %.3g kg/m³, time step %.3g s", m.young_modulus, m.density, h);
  const bool definite = reason.find("positive definite") != std::string::npos;
  return "could not set up its solver (" + reason + ")" + (definite ? ": too stiff or too light for the time step? (" : " (") + numbers + ")";
}

}  // namespace toonfem::detail
