#include "mpm/harness/scene_file.hpp"

#include <limits>

#include <fmt/format.h>

#include <cmath>
#include <numbers>
#include <initializer_list>
#include <toml++/toml.h>

#include "mpm/harness/errors.hpp"
#include "mpm/physics/materials/model.hpp"

namespace mpm {

namespace {

std::string type_name(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a number";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::array: return "an array";
    case toml::node_type::table: return "a table";
    default: return "a date or time";
  }
}

class Reader {
 public:
  explicit Reader(std::filesystem::path file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const toml::node* at, const std::string& msg) const {
    if (at && at->source().begin.line > 0)
      throw UsageError(fmt::format("{}:{}: {}", file_.string(), at->source().begin.line, msg));
    throw UsageError(fmt::format("{}: {}", file_.string(), msg));
  }

  // Every key of the table must be one of `allowed`.
  void only(const toml::table& t, const std::string& where, std::initializer_list<std::string_view> allowed) const {
    for (auto&& [k, v] : t) {
      bool ok = false;
      for (auto a : allowed) ok = ok || k.str() == a;
      if (!ok) {
        std::string list;
        for (auto a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
        fail(&v, fmt::format("unknown key '{}' in {}; valid keys: {}", k.str(), where, list));
      }
    }
  }

  const toml::table* table(const toml::table& root, std::string_view name, bool required) const {
    const toml::node* n = root.get(name);
    if (!n) {
      if (required) fail(nullptr, fmt::format("missing table [{}]", name));
      return nullptr;
    }
    if (!n->is_table()) fail(n, fmt::format("'{}' must be a table, got {}", name, type_name(*n)));
    return n->as_table();
  }

  std::optional<double> number(const toml::table& t, const std::string& where, std::string_view key,
                               bool required) const {
    const toml::node* n = t.get(key);
    if (!n) {
      if (required) fail(&t, fmt::format("{} {}: missing (a number is required)", where, key));
      return std::nullopt;
    }
    if (!n->is_number()) fail(n, fmt::format("{} {}: expected a number, got {}", where, key, type_name(*n)));
    const double v = n->value<double>().value();
    if (!std::isfinite(v)) fail(n, fmt::format("{} {}: must be finite", where, key));
    return v;
  }

  std::optional<std::array<double, 3>> vec3(const toml::table& t, const std::string& where, std::string_view key) const {
    const toml::node* n = t.get(key);
    if (!n) return std::nullopt;
    const toml::array* a = n->as_array();
    if (!a || a->size() != 3)
      fail(n, fmt::format("{} {}: expected an array of 3 numbers, got {}", where, key, a ? fmt::format("{} values", a->size()) : type_name(*n)));
    std::array<double, 3> out{};
    for (int i = 0; i < 3; ++i) {
      const toml::node& e = *a->get(i);
      if (!e.is_number()) fail(n, fmt::format("{} {}[{}]: expected a number, got {}", where, key, i, type_name(e)));
      out[i] = e.value<double>().value();
      if (!std::isfinite(out[i])) fail(n, fmt::format("{} {}[{}]: must be finite, got {}", where, key, i, out[i]));
    }
    return out;
  }

  std::optional<std::string> string(const toml::table& t, const std::string& where, std::string_view key) const {
    const toml::node* n = t.get(key);
    if (!n) return std::nullopt;
    if (!n->is_string()) fail(n, fmt::format("{} {}: expected a string, got {}", where, key, type_name(*n)));
    return std::string(n->as_string()->get());
  }

  std::optional<bool> boolean(const toml::table& t, const std::string& where, std::string_view key) const {
    const toml::node* n = t.get(key);
    if (!n) return std::nullopt;
    if (!n->is_boolean()) fail(n, fmt::format("{} {}: expected true or false, got {}", where, key, type_name(*n)));
    return n->as_boolean()->get();
  }

  std::optional<std::int64_t> integer(const toml::table& t, const std::string& where, std::string_view key) const {
    const toml::node* n = t.get(key);
    if (!n) return std::nullopt;
    if (!n->is_integer()) fail(n, fmt::format("{} {}: expected an integer, got {}", where, key, type_name(*n)));
    return n->as_integer()->get();
  }

 private:
  std::filesystem::path file_;
};

}  // namespace

SceneFile read_scene_file(const std::filesystem::path& file) {
  Reader r(file);
  if (!std::filesystem::exists(file)) throw UsageError(file.string() + ": no such scene file");
  toml::table root;
  try {
    root = toml::parse_file(file.string());
  } catch (const toml::parse_error& e) {
    throw UsageError(fmt::format("{}:{}: {}", file.string(), e.source().begin.line, e.description()));
  }
  r.only(root, "the scene", {"grid", "time", "material", "effects", "collider", "particles"});
  SceneFile s;
  SimParams& p = s.params;
  p.gravity = {0, 0, 0};
  p.effects = EffectSet{};
  p.effects.gravity = false;

  const toml::table& grid = *r.table(root, "grid", true);
  r.only(grid, "[grid]", {"dx", "origin", "size"});
  p.dx = *r.number(grid, "[grid]", "dx", true);
  if (p.dx <= 0) r.fail(grid.get("dx"), "[grid] dx: must be positive");
  if (auto o = r.vec3(grid, "[grid]", "origin")) p.domain.origin = *o;
  if (auto sz = r.vec3(grid, "[grid]", "size")) {
    p.domain.size = *sz;
    for (double v : *sz)
      if (v <= 0) r.fail(grid.get("size"), "[grid] size: every extent must be positive");
  }

  const toml::table& time = *r.table(root, "time", true);
  r.only(time, "[time]", {"dt", "steps", "integrator", "newton_tol", "cg_tol", "max_newton", "max_cg", "preconditioner"});
  p.dt = *r.number(time, "[time]", "dt", true);
  if (p.dt <= 0) r.fail(time.get("dt"), "[time] dt: must be positive");
  if (auto st = r.integer(time, "[time]", "steps")) {
    if (*st < 0) r.fail(time.get("steps"), "[time] steps: must be >= 0");
    s.steps = int(*st);
  }

  if (auto integ = r.string(time, "[time]", "integrator")) {
    if (*integ == "explicit") s.integrator = Integrator::explicit_euler;
    else if (*integ == "implicit") s.integrator = Integrator::implicit_euler;
    else r.fail(time.get("integrator"), fmt::format("[time] integrator: unknown value '{}'; valid: explicit, implicit", *integ));
  }
  // The implicit solver's keys (docs/design.md §11): an error with the explicit integrator.
  const bool implicit = s.integrator == Integrator::implicit_euler;
  const auto implicit_only = [&](std::string_view key) {
    const toml::node* n = time.get(key);
    if (n && !implicit)
      r.fail(n, fmt::format("[time] {}: used by integrator = \"implicit\" only, and this scene's integrator is "
                            "\"explicit\" (add integrator = \"implicit\" or remove the key)", key));
    return n;
  };
  for (std::string_view key : {"newton_tol", "cg_tol"})
    if (const toml::node* n = implicit_only(key)) {
      const double v = *r.number(time, "[time]", key, true);
      if (!(v > 0 && v < 1)) r.fail(n, fmt::format("[time] {}: must be in (0, 1) (a relative residual), got {}", key, v));
      (key == "newton_tol" ? s.implicit.newton_tol : s.implicit.cg_tol) = v;
    }
  if (const toml::node* n = implicit_only("preconditioner")) {
    const std::string name = *r.string(time, "[time]", "preconditioner");
    if (name == "jacobi") s.implicit.preconditioner = Preconditioner::jacobi;
    else if (name == "block-jacobi") s.implicit.preconditioner = Preconditioner::block_jacobi;
    else if (name == "two-level") s.implicit.preconditioner = Preconditioner::two_level;
    else r.fail(n, fmt::format("[time] preconditioner: unknown value '{}'; valid: {}", name, kPreconditioners));
  }
  for (std::string_view key : {"max_newton", "max_cg"})
    if (const toml::node* n = implicit_only(key)) {
      const std::int64_t v = *r.integer(time, "[time]", key);
      if (v < 1 || v > 1000000) r.fail(n, fmt::format("[time] {}: must be an integer in [1, 1000000], got {}", key, v));
      (key == "max_newton" ? s.implicit.max_newton : s.implicit.max_cg) = int(v);
    }

  const toml::table& mat = *r.table(root, "material", true);
  r.only(mat, "[material]", {"model", "E", "nu", "density", "theta_c", "theta_s", "hardening", "friction_angle"});
  if (auto model = r.string(mat, "[material]", "model")) {
    bool found = false;
    for (int i = 0; i < kNumModels; ++i)
      if (*model == to_string(Model(i))) {
        p.material.model = Model(i);
        found = true;
      }
    if (!found)
      r.fail(mat.get("model"), fmt::format("[material] model: unknown model '{}'; valid: linear, corotated, neohookean, "
                                           "fluid, snow, sand", *model));
  }
  const Model model = p.material.model;
  if (!model_built(model))
    r.fail(mat.get("model"), fmt::format("[material] model: '{}' is not in this build (it holds: {}); configure with "
                                         "-DMPM_MODELS=\"...\" to add it", to_string(model), built_model_names()));
  p.E = *r.number(mat, "[material]", "E", true);
  p.nu = *r.number(mat, "[material]", "nu", true);
  if (p.E < 0) r.fail(mat.get("E"), "[material] E: must be >= 0");
  if (p.nu < 0 || p.nu >= 0.5) r.fail(mat.get("nu"), "[material] nu: must be in [0, 0.5)");
  if (auto d = r.number(mat, "[material]", "density", false)) {
    if (*d <= 0) r.fail(mat.get("density"), "[material] density: must be positive");
    s.density = *d;
  }
  // The model's own keys (docs/design.md §11); a key of another model is an error naming its model.
  const auto model_key = [&](std::string_view key, Model owner, double lo, double hi, bool hi_open, double& out) {
    const toml::node* n = mat.get(key);
    if (!n) return;
    if (model != owner)
      r.fail(n, fmt::format("[material] {}: used by model '{}' only, and this scene's model is '{}'", key,
                            to_string(owner), to_string(model)));
    const double v = *r.number(mat, "[material]", key, true);
    if (v < lo || (hi_open ? v >= hi : v > hi))
      r.fail(n, fmt::format("[material] {}: must be in [{}, {}{}, got {}", key, lo, hi, hi_open ? ")" : "]", v));
    out = v;
  };
  model_key("theta_c", Model::snow, 0.0, 1.0, true, p.material.theta_c);
  model_key("theta_s", Model::snow, 0.0, 1e3, false, p.material.theta_s);
  model_key("hardening", Model::snow, 0.0, 1e3, false, p.material.hardening);
  model_key("friction_angle", Model::sand, 0.0, 90.0, true, p.material.friction_angle);

  if (const toml::table* fx = r.table(root, "effects", false)) {
    r.only(*fx, "[effects]", {"gravity", "boundary", "damping"});
    if (auto g = r.vec3(*fx, "[effects]", "gravity")) p.gravity = *g;
    if (auto b = r.string(*fx, "[effects]", "boundary")) {
      if (*b == "none") p.effects.boundary = Boundary::none;
      else if (*b == "slip") p.effects.boundary = Boundary::slip;
      else if (*b == "sticky") p.effects.boundary = Boundary::sticky;
      else r.fail(fx->get("boundary"), fmt::format("[effects] boundary: unknown value '{}'; valid: slip, sticky, none", *b));
    }
    if (auto d = r.number(*fx, "[effects]", "damping", false)) {
      if (*d < 0) r.fail(fx->get("damping"), fmt::format("[effects] damping: must be >= 0 (1/s), got {}", *d));
      p.effects.damping = *d;
    }
  }
  p.effects.gravity = p.gravity[0] != 0 || p.gravity[1] != 0 || p.gravity[2] != 0;

  if (const toml::node* cn = root.get("collider")) {
    const toml::array* arr = cn->as_array();
    if (!arr || !arr->is_array_of_tables())
      r.fail(cn, fmt::format("'collider' must be an array of tables ([[collider]]), got {}", type_name(*cn)));
    for (std::size_t ci = 0; ci < arr->size(); ++ci) {
      const toml::table& ct = *arr->get(ci)->as_table();
      const std::string where = fmt::format("[[collider]] #{}", ci + 1);
      Collider c;
      const auto shape = r.string(ct, where, "shape");
      if (!shape) r.fail(&ct, where + " shape: missing (plane, sphere, box or arc)");
      if (*shape == "plane") c.shape = Shape::plane;
      else if (*shape == "sphere") c.shape = Shape::sphere;
      else if (*shape == "box") c.shape = Shape::box;
      else if (*shape == "arc") c.shape = Shape::arc;
      else r.fail(ct.get("shape"), fmt::format("{} shape: unknown shape '{}'; valid: plane, sphere, box, arc", where, *shape));
      // Which shapes use which key.
      const auto used_by = [](std::string_view key) -> std::string_view {
        if (key == "point" || key == "normal") return "plane";
        if (key == "radius") return "sphere and arc";
        if (key == "half") return "box";
        if (key == "mass") return "sphere and box";
        if (key == "center" || key == "parent" || key == "hip_axis" || key == "motor_speed" || key == "phase" ||
            key == "offset" || key == "cpic")
          return "sphere, box and arc";
        if (key == "thickness" || key == "width" || key == "arc") return "arc";
        return "";
      };
      for (auto&& [k, v] : ct) {
        const std::string_view key = k.str();
        const bool common = key == "shape" || key == "velocity" || key == "angular_velocity" || key == "surface" ||
                            key == "friction";
        if (common) continue;
        const std::string_view users = used_by(key);
        if (users.empty())
          r.fail(&v, fmt::format("unknown key '{}' in {}; valid keys: shape, point, normal (plane), center (sphere, box, "
                                 "arc), radius (sphere, arc), half (box), thickness, width, arc (arc), velocity, "
                                 "angular_velocity, surface, friction, mass (sphere, box: a free body), parent, "
                                 "hip_axis, motor_speed, phase, offset (a child of a free body), cpic (sphere, box, arc)",
                                 key, where));
        if (users.find(to_string(c.shape)) == std::string_view::npos)
          r.fail(&v, fmt::format("{} {}: used by shape {} only, and this collider is a {}", where, key, users,
                                 to_string(c.shape)));
      }
      const auto need = [&](std::string_view key) {
        if (!ct.contains(key)) r.fail(&ct, fmt::format("{} {}: missing (a {} needs it)", where, key, to_string(c.shape)));
      };
      if (c.shape == Shape::plane) {
        need("point");
        need("normal");
        c.center = *r.vec3(ct, where, "point");
        const auto nrm = *r.vec3(ct, where, "normal");
        const double len = std::sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
        if (!(len > 0)) r.fail(ct.get("normal"), where + " normal: must not be zero");
        for (int a = 0; a < 3; ++a) c.normal[a] = nrm[a] / len;
      } else {
        need("center");
        c.center = *r.vec3(ct, where, "center");
        if (c.shape == Shape::sphere || c.shape == Shape::arc) {
          need("radius");
          c.radius = *r.number(ct, where, "radius", true);
          if (!(c.radius > 0)) r.fail(ct.get("radius"), fmt::format("{} radius: must be positive, got {}", where, c.radius));
        }
        if (c.shape == Shape::arc) {
          for (const char* key : {"thickness", "width", "arc"}) need(key);
          c.thickness = *r.number(ct, where, "thickness", true);
          c.width = *r.number(ct, where, "width", true);
          if (!(c.thickness > 0) || !(c.thickness < 2 * c.radius))
            r.fail(ct.get("thickness"), fmt::format("{} thickness: must be in (0, 2 radius), got {}", where, c.thickness));
          if (!(c.width > 0)) r.fail(ct.get("width"), fmt::format("{} width: must be positive, got {}", where, c.width));
          const toml::array* a = ct.get("arc")->as_array();
          if (!a || a->size() != 2 || !a->get(0)->is_number() || !a->get(1)->is_number())
            r.fail(ct.get("arc"), where + " arc: expected an array of 2 numbers (the end angles, rad)");
          c.arc = {a->get(0)->value<double>().value(), a->get(1)->value<double>().value()};
          if (!std::isfinite(c.arc[0]) || !std::isfinite(c.arc[1]) || !(c.arc[0] < c.arc[1]) ||
              !(c.arc[1] - c.arc[0] <= 2 * std::numbers::pi))
            r.fail(ct.get("arc"), fmt::format("{} arc: the angles must be finite with arc[0] < arc[1] <= arc[0] + 2 pi, got "
                                              "[{}, {}]", where, c.arc[0], c.arc[1]));
        } else if (c.shape == Shape::box) {
          need("half");
          c.half = *r.vec3(ct, where, "half");
          for (double h : c.half)
            if (!(h > 0)) r.fail(ct.get("half"), fmt::format("{} half: every half extent must be positive", where));
        }
      }
      if (auto v = r.vec3(ct, where, "velocity")) c.velocity = *v;
      if (auto w = r.vec3(ct, where, "angular_velocity")) c.angular_velocity = *w;
      if (auto sf = r.string(ct, where, "surface")) {
        if (*sf == "slip") c.surface = Surface::slip;
        else if (*sf == "sticky") c.surface = Surface::sticky;
        else r.fail(ct.get("surface"), fmt::format("{} surface: unknown value '{}'; valid: slip, sticky", where, *sf));
      }
      if (auto f = r.number(ct, where, "friction", false)) {
        if (c.surface != Surface::slip)
          r.fail(ct.get("friction"), fmt::format("{} friction: used by surface 'slip' only (a sticky collider has no "
                                                 "sliding to resist)", where));
        if (*f < 0) r.fail(ct.get("friction"), fmt::format("{} friction: must be >= 0, got {}", where, *f));
        c.friction = *f;
      }
      if (auto m = r.number(ct, where, "mass", false)) {
        if (!(*m > 0))
          r.fail(ct.get("mass"), fmt::format("{} mass: must be positive (kg; leave it out for a collider that moves as "
                                             "prescribed), got {}", where, *m));
        c.mass = *m;
      }
      if (auto cp = r.boolean(ct, where, "cpic")) {
        c.cpic = *cp;
        std::size_t n = 0;
        for (const Collider& prev : p.effects.colliders) n += prev.cpic ? 1 : 0;
        if (c.cpic && n >= std::size_t(kMaxCpicColliders))
          r.fail(ct.get("cpic"), fmt::format("{} cpic: at most {} colliders of a scene take the CPIC rule", where,
                                             kMaxCpicColliders));
      }
      // A kinematic child: its parent a free body earlier in the file.
      const bool child_key = ct.contains("hip_axis") || ct.contains("motor_speed") || ct.contains("phase") ||
                             ct.contains("offset");
      if (const toml::node* pn = ct.get("parent")) {
        const auto k = pn->value<std::int64_t>();
        const auto& prev = p.effects.colliders;
        if (!k || *k < 1 || std::size_t(*k) > prev.size() || !(prev[std::size_t(*k - 1)].mass > 0) ||
            prev[std::size_t(*k - 1)].parent >= 0)
          r.fail(pn, fmt::format("{} parent: must be the number of an earlier [[collider]] with a mass (a free body; "
                                 "colliders are numbered from 1 in file order)", where));
        c.parent = int(*k - 1);
        for (const char* key : {"mass", "velocity", "angular_velocity"})
          if (ct.contains(key))
            r.fail(ct.get(key), fmt::format("{} {}: a child moves with its parent (give the parent's instead)", where, key));
        if (auto ax = r.vec3(ct, where, "hip_axis")) {
          const double len = std::sqrt((*ax)[0] * (*ax)[0] + (*ax)[1] * (*ax)[1] + (*ax)[2] * (*ax)[2]);
          if (!(len > 0)) r.fail(ct.get("hip_axis"), where + " hip_axis: must not be zero");
          for (int a = 0; a < 3; ++a) c.hip_axis[a] = (*ax)[a] / len;
        }
        if (auto w = r.number(ct, where, "motor_speed", false)) c.motor_speed = *w;
        if (auto ph = r.number(ct, where, "phase", false)) c.phase = *ph;
        if (auto off = r.vec3(ct, where, "offset")) c.offset = *off;
      } else if (child_key) {
        for (const char* key : {"hip_axis", "motor_speed", "phase", "offset"})
          if (ct.contains(key))
            r.fail(ct.get(key), fmt::format("{} {}: used by a child of a free body only (give parent = N)", where, key));
      }
      p.effects.colliders.push_back(c);
    }
  }

  if (implicit) {
    const toml::node* in = time.get("integrator");
    if (model != Model::linear && model != Model::corotated && model != Model::neohookean)
      r.fail(mat.get("model"), fmt::format("[material] model: '{}' has no stress differential for integrator = "
                                           "\"implicit\"; implicit models: {}", to_string(model), kImplicitModels));
    if (!p.effects.colliders.empty())
      r.fail(in, "[time] integrator = \"implicit\": [[collider]] is not supported by the implicit step (use "
                 "integrator = \"explicit\", or the domain boundary)");
    if (p.effects.damping > 0)
      r.fail(in, "[time] integrator = \"implicit\": [effects] damping is not supported by the implicit step (remove "
                 "it, or use integrator = \"explicit\")");
  }

  const toml::table& parts = *r.table(root, "particles", true);
  r.only(parts, "[particles]", {"file", "lattice"});
  const bool has_file = parts.contains("file"), has_lattice = parts.contains("lattice");
  if (has_file == has_lattice) r.fail(&parts, "[particles]: give exactly one of 'file' and 'lattice'");
  if (has_file) {
    const std::filesystem::path rel = *r.string(parts, "[particles]", "file");
    s.particle_file = rel.is_absolute() ? rel : file.parent_path() / rel;
  } else {
    const toml::node* ln = parts.get("lattice");
    if (!ln->is_table()) r.fail(ln, fmt::format("[particles] lattice: expected a table, got {}", type_name(*ln)));
    const toml::table& lt = *ln->as_table();
    const std::string where = "[particles] lattice";
    r.only(lt, where, {"lower", "upper", "per_cell", "arrangement", "seed"});
    const auto lower = r.vec3(lt, where, "lower"), upper = r.vec3(lt, where, "upper");
    if (!lower || !upper) r.fail(ln, where + ": 'lower' and 'upper' are required");
    LatticeSpec spec;
    const auto per_cell = r.integer(lt, where, "per_cell").value_or(8);
    spec.per_axis = int(std::lround(std::cbrt(double(per_cell))));
    if (per_cell < 1 || std::int64_t(spec.per_axis) * spec.per_axis * spec.per_axis != per_cell)
      r.fail(ln, fmt::format("{} per_cell: must be a cube (1, 8, 27, ...), got {}", where, per_cell));
    for (int a = 0; a < 3; ++a) {
      spec.cell_lo[a] = int(std::lround((*lower)[a] / p.dx));
      spec.cell_hi[a] = int(std::lround((*upper)[a] / p.dx));
      if (spec.cell_hi[a] <= spec.cell_lo[a])
        r.fail(ln, fmt::format("{}: upper must exceed lower by at least one cell (dx = {}) on every axis", where, p.dx));
    }
    if (auto arr = r.string(lt, where, "arrangement")) {
      try {
        spec.arrangement = parse_arrangement(*arr);
      } catch (const UsageError& e) {
        r.fail(ln, where + " arrangement: " + e.what());
      }
    }
    if (auto seed = r.integer(lt, where, "seed")) spec.seed = std::uint64_t(*seed);
    spec.density = s.density;
    s.lattice = spec;
  }
  return s;
}

std::optional<std::string> float_range_problem(const SimParams& p, Precision precision) {
  if (precision != Precision::f32) return std::nullopt;
  const double inv_dx = p.inv_dx();
  const std::pair<const char*, double> values[] = {
      {"[grid] dx", p.dx}, {"1 / dx", inv_dx}, {"M_p^-1 = 4 / dx^2", 4 * inv_dx * inv_dx}, {"[time] dt", p.dt},
      {"[material] E", p.E}, {"mu", p.mu()}, {"lambda", p.lambda()}, {"[effects] gravity x", p.gravity[0]},
      {"[effects] gravity y", p.gravity[1]}, {"[effects] gravity z", p.gravity[2]},
      {"[grid] origin x", p.domain.origin[0]}, {"[grid] origin y", p.domain.origin[1]},
      {"[grid] origin z", p.domain.origin[2]}, {"upper corner x", p.domain.origin[0] + p.domain.size[0]},
      {"upper corner y", p.domain.origin[1] + p.domain.size[1]}, {"upper corner z", p.domain.origin[2] + p.domain.size[2]}};
  for (const auto& [name, v] : values) {
    const double a = std::abs(v);
    if (a != 0 && (a > std::numeric_limits<float>::max() || a < std::numeric_limits<float>::min()))
      return fmt::format("{} = {:g} is outside float's normal range [{:g}, {:g}]", name, v,
                         double(std::numeric_limits<float>::min()), double(std::numeric_limits<float>::max()));
  }
  return std::nullopt;
}

double dense_grid_nodes(const SimParams& p) {
  double n = 1;
  for (int a = 0; a < 3; ++a)
    n *= std::ceil((p.domain.origin[a] + p.domain.size[a]) / p.dx) - std::floor(p.domain.origin[a] / p.dx) + 1 +
         2 * kGridPadding;
  return n;
}

}  // namespace mpm
