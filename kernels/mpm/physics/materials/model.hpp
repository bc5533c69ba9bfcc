// The material of a step as a compile-time choice. A scene's model (Model, types.hpp) selects
// one instantiation of each variant's P2G and G2P through with_model; inside it the stress
// and the plastic projection are plain calls on the model's struct (materials.hpp), so a
// linear scene runs exactly the code it ran before there were materials, and a snow scene
// holds no sand code.
//
//   Material<Md, T>           the struct of model Md on number type T (float, double, F8, D4,
//                             the FLOP counter's Counted)
//   make_material<Md, T>(p)   from SimParams (E, nu and the model's keys)
//   kirchhoff(m, F, jp)       tau, for every model (jp is read by snow only)
//   plastic_project(m, F, jp) after the F update: the fluid's F = J^(1/3) I, the return
//                             mappings of snow and sand; nothing for the elastic models
//   with_model(model, fn)     fn.template operator()<Md>() for the runtime model, with
//                             subnormals flushed (fp_env.hpp); a model the build leaves out
//                             (MPM_MODELS, CMake) throws ModelNotBuilt
#pragma once

#include <optional>
#include <stdexcept>
#include <string>

#include "mpm/fp_env.hpp"
#include "mpm/physics/materials/materials.hpp"
#include "mpm/target.hpp"
#include "mpm/types.hpp"

// The models this build holds, as a bit mask over Model (set by CMake from MPM_MODELS).
#ifndef MPM_MODEL_MASK
#define MPM_MODEL_MASK 0x3f
#endif

namespace mpm {

constexpr bool model_built(Model m) { return (MPM_MODEL_MASK >> int(m)) & 1; }
// "linear, corotated, ..." : the models this build holds, for error messages.
inline std::string built_model_names() {
  std::string s;
  for (int i = 0; i < kNumModels; ++i)
    if (model_built(Model(i))) {
      if (!s.empty()) s += ", ";
      s += to_string(Model(i));
    }
  return s;
}
// Thrown for a model the build does not hold.
struct ModelNotBuilt : std::runtime_error {
  explicit ModelNotBuilt(Model m)
      : std::runtime_error("material model '" + std::string(to_string(m)) + "' is not in this build (it holds: " +
                           built_model_names() + "); configure with -DMPM_MODELS=\"...\" to add it") {}
};

MPM_TARGET_BEGIN

template <Model Md, class T>
struct MaterialOf;
template <class T>
struct MaterialOf<Model::linear, T> { using type = LinearMaterial<T>; };
template <class T>
struct MaterialOf<Model::corotated, T> { using type = CorotatedMaterial<T>; };
template <class T>
struct MaterialOf<Model::neohookean, T> { using type = NeoHookeanMaterial<T>; };
template <class T>
struct MaterialOf<Model::fluid, T> { using type = FluidMaterial<T>; };
template <class T>
struct MaterialOf<Model::snow, T> { using type = SnowMaterial<T>; };
template <class T>
struct MaterialOf<Model::sand, T> { using type = SandMaterial<T>; };
template <Model Md, class T>
using Material = typename MaterialOf<Md, T>::type;

template <Model Md, class T>
inline Material<Md, T> make_material(const SimParams& p) {
  const MaterialKeys& m = p.material;
  if constexpr (Md == Model::snow)
    return Material<Md, T>(p.E, p.nu, m.theta_c, m.theta_s, m.hardening);
  else if constexpr (Md == Model::sand)
    return Material<Md, T>(p.E, p.nu, m.friction_angle);
  else
    return Material<Md, T>(p.E, p.nu);
}

template <Model Md, class T>
[[gnu::always_inline]] inline Mat3<T> kirchhoff(const Material<Md, T>& m, const Mat3<T>& F, [[maybe_unused]] T jp) {
  if constexpr (Md == Model::snow)
    return m.tau(F, jp);
  else
    return m.tau(F);
}

// Whether the model changes F (and jp) after the F update.
constexpr bool projects(Model m) { return m == Model::fluid || is_plastic(m); }

template <Model Md, class T>
[[gnu::always_inline]] inline void plastic_project([[maybe_unused]] const Material<Md, T>& m,
                                                   [[maybe_unused]] Mat3<T>& F, [[maybe_unused]] T& jp) {
  if constexpr (Md == Model::fluid) {
    F = m.project(F);
  } else if constexpr (is_plastic(Md)) {
    const PlasticState<T> s = m.project(F, jp);
    F = s.F;
    jp = s.jp;
  }
}

// The projection of a model that carries_stress (types.hpp), returning the stress of the
// projected F: kirchhoff() of the new F, to rounding, from what the projection computed. G2P
// stores it for the next P2G (BlockedTransfer) or hands it to the next P2G at once (the fused
// pass). Sand's return mapping gives the stress from its own SVD (SandMaterial::return_map,
// tau_after), without a second one. q is a quaternion a layout keeps beside the particle
// (kVq, particles.hpp), or null: with q, the SVD starts from the guess q of its V and leaves
// its own there (svd3_from).
template <Model Md, class T>
[[gnu::always_inline]] inline Mat3<T> project_with_stress(const Material<Md, T>& m, Mat3<T>& F, T& jp, T* q = nullptr) {
  static_assert(carries_stress(Md), "only a model that carries_stress has a projection that gives its stress");
  const auto r = q ? m.return_map_of(F, jp, svd3_from(F, q)) : m.return_map(F, jp);
  F = r.state.F;
  jp = r.state.jp;
  return m.tau_after(r);
}

// Flush = false keeps IEEE subnormals (PolyPIC: its Gram-Schmidt divides by axis norms
// that DAZ would turn from tiny into 0, see fp_env.hpp).
template <bool Flush = true, class Fn>
inline void with_model(Model m, Fn&& f) {
  [[maybe_unused]] std::optional<FlushSubnormals> ftz;  // fp_env.hpp: the SVD's converged Jacobi terms are subnormal
  if constexpr (Flush) ftz.emplace();
  const auto one = [&]<Model Md>() {
    if constexpr (model_built(Md))
      f.template operator()<Md>();
    else
      throw ModelNotBuilt(Md);
  };
  switch (m) {
    case Model::linear: one.template operator()<Model::linear>(); return;
    case Model::corotated: one.template operator()<Model::corotated>(); return;
    case Model::neohookean: one.template operator()<Model::neohookean>(); return;
    case Model::fluid: one.template operator()<Model::fluid>(); return;
    case Model::snow: one.template operator()<Model::snow>(); return;
    case Model::sand: one.template operator()<Model::sand>(); return;
  }
}

MPM_TARGET_END
}  // namespace mpm
