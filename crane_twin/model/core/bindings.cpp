// Python bindings of the crane core (module crane_twin.model._core), by pybind11.
//
// Arrays are taken as they are, never converted: an argument of the wrong dtype, shape or memory layout is
// a ValueError naming it (a silent copy of an output array would lose what the core writes into it).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <initializer_list>
#include <string>
#include <vector>

#include "decimate.hpp"
#include "dynamics.hpp"
#include "integrator.hpp"
#include "kinematics.hpp"
#include "messages.hpp"
#include "model.hpp"
#include "outputs.hpp"
#include "setpoints.hpp"
#include "single_mass.hpp"
#include "stream.hpp"

#ifndef CRANE_CORE_BUILD_ID
#define CRANE_CORE_BUILD_ID "unknown"
#endif

namespace py = pybind11;
using namespace crane;

namespace {

// The data of a C-contiguous numpy array of T with the given shape (-1: any extent).
template <typename T>
T* buffer(const py::object& obj, const char* name, std::initializer_list<py::ssize_t> shape, bool writeable,
          py::ssize_t* extents = nullptr) {
  if (!py::isinstance<py::array_t<T>>(obj))
    throw py::value_error(std::string(name) + ": expected a numpy array of " +
                          (sizeof(T) == 8 && std::is_floating_point<T>::value ? "float64" : "int64"));
  py::array a = py::reinterpret_borrow<py::array>(obj);
  if (a.ndim() != py::ssize_t(shape.size()))
    throw py::value_error(std::string(name) + ": expected " + std::to_string(shape.size()) + " dimension(s), got " +
                          std::to_string(a.ndim()));
  int k = 0;
  for (py::ssize_t want : shape) {
    if (want >= 0 && a.shape(k) != want)
      throw py::value_error(std::string(name) + ": dimension " + std::to_string(k) + " must be " +
                            std::to_string(want) + ", got " + std::to_string(a.shape(k)));
    if (extents) extents[k] = a.shape(k);
    ++k;
  }
  if (!(a.flags() & py::array::c_style)) throw py::value_error(std::string(name) + ": must be C-contiguous");
  if (writeable && !a.writeable()) throw py::value_error(std::string(name) + ": must be writeable");
  return static_cast<T*>(const_cast<void*>(a.data()));
}

const double* in(const py::object& o, const char* name, std::initializer_list<py::ssize_t> shape,
                 py::ssize_t* extents = nullptr) {
  return buffer<double>(o, name, shape, false, extents);
}
double* out(const py::object& o, const char* name, std::initializer_list<py::ssize_t> shape,
            py::ssize_t* extents = nullptr) {
  return buffer<double>(o, name, shape, true, extents);
}

Friction friction_from_row(const double* r) {
  return {r[0] > 0.0, r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10], r[11], r[12]};
}

// A table row of consecutive 3-vectors into the named fields of a support.
void unpack(const double* row, std::initializer_list<double*> triplets) {
  for (double* t : triplets) {
    for (int k = 0; k < 3; ++k) t[k] = row[k];
    row += 3;
  }
}

// The Model from crane_twin.model.arrays' tables (their layouts are documented there).
Model make_model(const py::object& bodies, const py::object& lengths, const py::object& bsup, const py::object& ssup,
                 const py::object& drv, const py::object& fric, const py::object& pts, const py::object& misc) {
  Model m{};
  const double* b = in(bodies, "bodies", {NBODY, 13});
  for (int i = 0; i < NBODY; ++i) {
    const double* r = b + 13 * i;
    m.bodies[i].mass = r[0];
    for (int k = 0; k < 3; ++k) m.bodies[i].com[k] = r[1 + k];
    for (int k = 0; k < 9; ++k) m.bodies[i].inertia[k] = r[4 + k];
  }
  const double* l = in(lengths, "lengths", {4});
  for (int k = 0; k < 4; ++k) m.lengths[k] = l[k];
  py::ssize_t nb[2], ns[2];
  const double* bs = in(bsup, "bsup", {-1, 12}, nb);
  for (py::ssize_t i = 0; i < nb[0]; ++i) {
    BaseSupport s;
    unpack(bs + 12 * i, {s.point, s.anchor, s.stiffness, s.damping});
    m.base_supports.push_back(s);
  }
  const double* ss = in(ssup, "ssup", {-1, 12}, ns);
  for (py::ssize_t i = 0; i < ns[0]; ++i) {
    SeatSupport s;
    unpack(ss + 12 * i, {s.seat_point, s.column_point, s.stiffness, s.damping});
    m.seat_supports.push_back(s);
  }
  const double* dr = in(drv, "drv", {NJ, 3});
  for (int i = 0; i < NJ; ++i) m.drives[i] = {dr[3 * i] > 0.0, dr[3 * i + 1], dr[3 * i + 2]};
  const double* fr = in(fric, "fric", {NJ, 13});
  for (int i = 0; i < NJ; ++i) m.friction[i] = friction_from_row(fr + 13 * i);
  const double* pt = in(pts, "pts", {NPOINT, 4});
  for (int i = 0; i < NPOINT; ++i) {
    m.points[i].carrier = int(pt[4 * i]);
    for (int k = 0; k < 3; ++k) m.points[i].where[k] = pt[4 * i + 1 + k];
  }
  const double* mi = in(misc, "misc", {4});
  m.gravity = mi[0];
  m.reading = mi[1] == 1.0 ? Reading::force : Reading::coefficient;
  m.loop_tol = mi[2];
  m.loop_maxit = int(mi[3]);
  return m;
}

Reading reading_of(int reading) { return reading == 1 ? Reading::force : Reading::coefficient; }

// A copy of a block of Data as a numpy array.
py::array_t<double> copy_of(const double* p, std::initializer_list<py::ssize_t> shape) {
  py::array_t<double> a(shape);
  std::copy(p, p + a.size(), a.mutable_data());
  return a;
}

// A stream's decimator from its design: sos (sections, 6) and zi (sections, 2), both (0, k) for factor 1.
StreamDecimator stream_decimator(const py::object& sos, const py::object& zi, py::ssize_t channels,
                                 py::ssize_t factor, const char* name) {
  py::ssize_t se[2];
  const double* s = in(sos, (std::string(name) + " sos").c_str(), {-1, 6}, se);
  const double* z = in(zi, (std::string(name) + " zi").c_str(), {se[0], 2});
  if (factor < 1 || (se[0] == 0) != (factor == 1))
    throw py::value_error(std::string(name) + ": factor " + std::to_string(factor) +
                          " needs sections (and factor 1 none)");
  return StreamDecimator(std::vector<double>(s, s + 6 * se[0]), std::vector<double>(z, z + 2 * se[0]), channels,
                         factor);
}

}  // namespace

PYBIND11_MODULE(_core, mod) {
  mod.doc() = "The crane's compiled core: kinematics, dynamics with LuGre friction, RK4 blocks, outputs, "
              "the decimator's filter and the setpoint evaluation.";
  mod.attr("BUILD_ID") = CRANE_CORE_BUILD_ID;
  mod.attr("STATE_SIZE") = STATE_SIZE;

  py::class_<Model>(mod, "Model", "The constant numbers of one load case (crane_twin.model.arrays' tables).")
      .def(py::init(&make_model), py::arg("bodies"), py::arg("lengths"), py::arg("bsup"), py::arg("ssup"),
           py::arg("drv"), py::arg("fric"), py::arg("pts"), py::arg("misc"))
      .def_property_readonly("n_base_supports", [](const Model& m) { return m.base_supports.size(); })
      .def_property_readonly("n_seat_supports", [](const Model& m) { return m.seat_supports.size(); })
      .def_readonly("gravity", &Model::gravity);

  py::class_<Data>(mod, "Data", "Scratch of the evaluations; the properties are copies of the last one's values.")
      .def(py::init([]() { return new Data{}; }))
      .def_property_readonly("R", [](const Data& d) { return copy_of(&d.R[0][0][0], {NBODY, 3, 3}); },
                             "world rotations of base, links 1..7, seat (9, 3, 3)")
      .def_property_readonly("p", [](const Data& d) { return copy_of(&d.p[0][0], {NBODY, 3}); },
                             "world origins of the frames (9, 3) [m]")
      .def_property_readonly("Vc", [](const Data& d) { return copy_of(&d.Vc[0][0], {NC, 6}); },
                             "spatial velocities of the chain bodies (13, 6)")
      .def_property_readonly("Vs", [](const Data& d) { return copy_of(&d.Vs[0][0], {NS, 6}); },
                             "spatial velocities of the seat chain (6, 6)")
      .def_property_readonly("M_chain", [](const Data& d) { return copy_of(&d.M[0][0], {NC, NC}); },
                             "mass matrix of base + crane (13, 13)")
      .def_property_readonly("M_seat", [](const Data& d) { return copy_of(&d.Ms[0][0], {NS, NS}); },
                             "mass matrix of the seat (6, 6)")
      .def_property_readonly("bias", [](const Data& d) { return copy_of(d.bias, {NQ}); },
                             "RNEA at zero acceleration, C qd + g - s (19,)")
      .def_property_readonly("reaction", [](const Data& d) { return copy_of(&d.reaction[0][0], {NC, 6}); },
                             "joint reaction wrenches (world, at the origin), rows 6..12 the crane joints (13, 6)")
      .def_property_readonly("normal_load", [](const Data& d) { return copy_of(d.normal_load, {NJ}); })
      .def_property_readonly("friction", [](const Data& d) { return copy_of(d.friction, {NJ}); })
      .def_property_readonly("mu", [](const Data& d) { return copy_of(d.mu, {NJ}); })
      .def_property_readonly("drive_torque", [](const Data& d) { return copy_of(d.drive_torque, {NJ}); })
      .def_readonly("support_energy", &Data::support_energy)
      .def_readonly("loop_iterations", &Data::loop_iterations)
      .def_readonly("loop_change", &Data::loop_change);

  py::class_<StreamBlocks>(mod, "StreamBlocks",
                           "The simulator node's streams block after block: RK4 steps, then the Imu, joint and "
                           "loads decimators (stream.hpp).")
      .def(py::init([](py::object asos, py::object azi, py::ssize_t afactor, py::object jsos, py::object jzi,
                       py::ssize_t jfactor, py::object lsos, py::object lzi, py::ssize_t lfactor) {
             return new StreamBlocks(stream_decimator(asos, azi, ACCEL_CHANNELS, afactor, "accel"),
                                     stream_decimator(jsos, jzi, JOINT_CHANNELS, jfactor, "joint"),
                                     stream_decimator(lsos, lzi, LOADS_CHANNELS, lfactor, "loads"));
           }),
           py::arg("accel_sos"), py::arg("accel_zi"), py::arg("accel_factor"), py::arg("joint_sos"),
           py::arg("joint_zi"), py::arg("joint_factor"), py::arg("loads_sos"), py::arg("loads_zi"),
           py::arg("loads_factor"))
      .def(
          "advance",
          [](StreamBlocks& sb, const Model& m, Data& d, py::object state, py::object dpos, py::object dvel, double h,
             py::object stats) {
            py::ssize_t e[2];
            const double* dp = in(dpos, "dpos", {-1, NDRIVE}, e);
            if (e[0] % 2 != 1) throw py::value_error("dpos: 2n + 1 rows");
            const int n = int((e[0] - 1) / 2);
            const double* dv = in(dvel, "dvel", {e[0], NDRIVE});
            double* st = out(state, "state", {STATE_SIZE});
            Stats s{out(stats, "stats", {4})};
            const py::ssize_t mm = sb.accel().outputs(n), k = sb.joint().outputs(n), l = sb.loads().outputs(n);
            py::array_t<double> accel({mm, py::ssize_t(ACCEL_CHANNELS)}), quat({mm, py::ssize_t(NPOINT), py::ssize_t(4)});
            py::array_t<double> joint({k, py::ssize_t(2 * NQ)}), effort({k, py::ssize_t(NQ)});
            py::array_t<double> loads({l, py::ssize_t(LOADS_CHANNELS)});
            const StreamOutputs o{accel.mutable_data(), quat.mutable_data(), joint.mutable_data(),
                                  effort.mutable_data(), loads.mutable_data()};
            Status status;
            {
              py::gil_scoped_release nogil;
              status = sb.advance(m, d, st, dp, dv, n, h, s, o);
            }
            return py::make_tuple(int(status), accel, quat, joint, effort, loads);
          },
          py::arg("model"), py::arg("data"), py::arg("state"), py::arg("dpos"), py::arg("dvel"), py::arg("h"),
          py::arg("stats"),
          "Integrate n RK4 steps of h [s] (dpos, dvel (2n + 1, 5)) and decimate them: (status as advance_block's, "
          "accel (m, 24), quat (m, 4, 4), joint (k, 38) q and qd, effort (k, 19), loads (l, 42)).");

  mod.def(
      "frames",
      [](py::object q, py::object lengths, py::object R, py::object p) {
        frames(in(q, "q", {-1}), in(lengths, "lengths", {4}),
               reinterpret_cast<double(*)[3][3]>(out(R, "R", {NBODY, 3, 3})),
               reinterpret_cast<double(*)[3]>(out(p, "p", {NBODY, 3})));
      },
      "World frames R (9, 3, 3), p (9, 3) of base, links 1..7 and seat at q (>= 19).");
  mod.def(
      "quaternion",
      [](py::object R, py::object q) {
        quaternion(reinterpret_cast<const double(*)[3]>(in(R, "R", {3, 3})), out(q, "out", {4}));
      },
      "Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (3, 3) into out (4,).");
  mod.def(
      "kinematics_and_bias",
      [](const Model& m, Data& d, py::object q, py::object qd) {
        return kinematics_and_bias(m, d, in(q, "q", {NQ}), in(qd, "qd", {NQ}));
      },
      "Frames, velocities, bias and mass matrix at (q, qd) into data; returns the supports' energy [J].");
  mod.def(
      "dynamics",
      [](const Model& m, Data& d, py::object q, py::object qd, py::object z0, double tau, py::object qdr,
         py::object qddr, py::object guess, py::object qdd) {
        return dynamics(m, d, in(q, "q", {NQ}), in(qd, "qd", {NQ}), in(z0, "z0", {NJ}), tau, in(qdr, "qdr", {NJ}),
                        in(qddr, "qddr", {NJ}), in(guess, "guess", {NQ}), out(qdd, "qdd", {NQ}));
      },
      py::arg("model"), py::arg("data"), py::arg("q"), py::arg("qd"), py::arg("z0"), py::arg("tau"),
      py::arg("qdr"), py::arg("qddr"), py::arg("guess"), py::arg("qdd"),
      "Accelerations qdd (19,) at a stage tau [s] into the step from the bristle states z0 (7,), drive "
      "setpoints qdr and rates qddr (7,), friction loop started at guess; False if M is not positive definite.");
  mod.def(
      "energy",
      [](const Model& m, Data& d, py::object q, py::object qd, py::object qdr) {
        return energy(m, d, in(q, "q", {NQ}), in(qd, "qd", {NQ}), in(qdr, "qdr", {NJ}));
      },
      "Total mechanical energy [J], drive springs measured from qdr (7,).");
  mod.def(
      "evaluate_state",
      [](const Model& m, Data& d, py::object state, py::object dpos0, py::object dvel0) {
        return evaluate_state(m, d, out(state, "state", {STATE_SIZE}), in(dpos0, "dpos0", {NDRIVE}),
                              in(dvel0, "dvel0", {NDRIVE}));
      },
      "Fill the cached accelerations and normal loads of state at its q, qd, z and drive input.");
  mod.def(
      "advance_block",
      [](const Model& m, Data& d, py::object state, py::object dpos, py::object dvel, double h, py::object o_q,
         py::object o_qd, py::object o_drv, py::object o_f, py::object o_mu, py::object o_rf, py::object o_rm,
         py::object o_acc, py::object o_angvel, py::object o_quat, py::object stats) {
        py::ssize_t e[2];
        double* q = out(o_q, "o_q", {-1, NQ}, e);
        const py::ssize_t n = e[0];
        BlockOutputs o{q,
                       out(o_qd, "o_qd", {n, NQ}),
                       out(o_drv, "o_drv", {n, NDRIVE}),
                       out(o_f, "o_f", {n, NJ}),
                       out(o_mu, "o_mu", {n, NJ}),
                       out(o_rf, "o_rf", {n, NJ, 3}),
                       out(o_rm, "o_rm", {n, NJ, 3}),
                       out(o_acc, "o_acc", {n, NPOINT, 3}),
                       out(o_angvel, "o_angvel", {n, NPOINT, 3}),
                       out(o_quat, "o_quat", {n, NPOINT, 4})};
        double* st = out(state, "state", {STATE_SIZE});
        const double* dp = in(dpos, "dpos", {2 * n + 1, NDRIVE});
        const double* dv = in(dvel, "dvel", {2 * n + 1, NDRIVE});
        Stats s{out(stats, "stats", {4})};
        py::gil_scoped_release nogil;
        return int(advance_block(m, d, st, dp, dv, int(n), h, o, s));
      },
      "Integrate n = len(o_q) RK4 steps of h [s]; 0 ok, 1 diverged, 2 mass matrix not positive definite.");
  mod.def(
      "lugre_stage",
      [](double v, double z0, double tau, double nload, py::object prm, int reading) {
        const LuGre r = lugre_stage(v, z0, tau, nload, friction_from_row(in(prm, "prm", {13})), reading_of(reading));
        return py::make_tuple(r.force, r.mu, r.z, r.zd);
      },
      "(friction, coefficient, z, zdot) of one joint at a stage tau [s] from z0 (fric row prm, reading 0 "
      "coefficient, 1 force).");
  mod.def(
      "lugre_advance",
      [](double v, double z0, double h, double nload, py::object prm, int reading) {
        return lugre_advance(v, z0, h, nload, friction_from_row(in(prm, "prm", {13})), reading_of(reading));
      },
      "Bristle state after a step h [s] at mean velocity v.");
  mod.def(
      "prescribed_motion",
      [](py::object x, double h, py::object prm) {
        py::ssize_t e[1];
        const double* xs = in(x, "x", {-1}, e);
        const int n = int((e[0] - 1) / 2);
        py::array_t<double> res(n + 1);
        prescribed_motion(xs, n, h, friction_from_row(in(prm, "prm", {13})), res.mutable_data());
        return res;
      },
      "Friction at the end of each step along a displacement sampled at half steps.");
  mod.def(
      "spring_pulled_mass",
      [](double mass, double k, double v_pull, int n, double h, py::object prm) {
        py::array_t<double> res({py::ssize_t(n), py::ssize_t(4)});
        spring_pulled_mass(mass, k, v_pull, n, h, friction_from_row(in(prm, "prm", {13})), res.mutable_data());
        return res;
      },
      "Spring-pulled mass with LuGre friction: (n, 4) time, position, velocity, friction.");
  mod.def(
      "sos_decimate",
      [](py::object sos, py::object x, py::object z0, py::object z1, py::ssize_t first, py::ssize_t factor,
         py::object o, py::object cur) {
        py::ssize_t se[2], xe[2];
        const double* s = in(sos, "sos", {-1, 6}, se);
        const double* xs = in(x, "x", {-1, -1}, xe);
        double* a = out(z0, "z0", {se[0], xe[1]});
        double* b = out(z1, "z1", {se[0], xe[1]});
        double* c = out(cur, "cur", {xe[1]});
        if (!py::isinstance<py::array_t<double>>(o)) throw py::value_error("out: expected a numpy array of float64");
        py::array oa = py::reinterpret_borrow<py::array>(o);
        const py::ssize_t m = first < xe[0] ? (xe[0] - 1 - first) / factor + 1 : 0;
        if (oa.ndim() != 2 || oa.shape(0) != m || oa.shape(1) != xe[1] || !oa.writeable())
          throw py::value_error("out: expected a writeable (" + std::to_string(m) + ", " + std::to_string(xe[1]) +
                                ") array");
        if (factor < 1 || first < 0) throw py::value_error("factor must be >= 1 and first >= 0");
        double* od = static_cast<double*>(oa.mutable_data());
        sos_decimate(s, int(se[0]), xs, xe[0], xe[1], a, b, first, factor, od, oa.strides(0) / 8, oa.strides(1) / 8,
                     c);
      },
      "Filter x (n, channels) through the sections, keep rows first, first + factor, ... in out (any strides).");
  mod.def(
      "evaluate_knots",
      [](py::object kt, py::object kp, py::object kv, py::object ka, py::object t, py::object pos, py::object vel,
         py::object acc) {
        py::ssize_t ke[1], pe[2], te[1];
        const std::int64_t* k = buffer<std::int64_t>(kt, "kt", {-1}, false, ke);
        if (ke[0] < 1) throw py::value_error("kt: at least one knot");
        const double* p = in(kp, "kp", {ke[0], -1}, pe);
        const double* v = in(kv, "kv", {ke[0], pe[1]});
        const double* a = in(ka, "ka", {ke[0], pe[1]});
        const std::int64_t* ts = buffer<std::int64_t>(t, "t_ns", {-1}, false, te);
        evaluate_knots(k, ke[0], p, v, a, pe[1], ts, te[0], out(pos, "pos", {te[0], pe[1]}),
                       out(vel, "vel", {te[0], pe[1]}), out(acc, "acc", {te[0], pe[1]}));
      },
      "Setpoints pos, vel, acc (m, drives) at times t_ns [ns] from knots kt [ns], kp, kv, ka.");
  mod.def(
      "fill_messages",
      [](py::bytes tmpl, py::object stamp_at, py::object runs, py::object stamps, py::sequence values) {
        char* tp;
        py::ssize_t size;
        if (PyBytes_AsStringAndSize(tmpl.ptr(), &tp, &size) != 0) throw py::error_already_set();
        py::ssize_t se[1], re[2], ne[1];
        const std::int64_t* sa = buffer<std::int64_t>(stamp_at, "stamp_at", {-1}, false, se);
        const std::int64_t* ru = buffer<std::int64_t>(runs, "runs", {-1, 2}, false, re);
        const std::int64_t* st = buffer<std::int64_t>(stamps, "stamps", {-1}, false, ne);
        for (py::ssize_t s = 0; s < se[0]; ++s)
          if (sa[s] < 0 || sa[s] + 8 > size) throw py::value_error("stamp_at: offset outside the template");
        py::ssize_t width = 0;
        for (py::ssize_t r = 0; r < re[0]; ++r) {
          if (ru[2 * r] < 0 || ru[2 * r + 1] < 0 || ru[2 * r] + 8 * ru[2 * r + 1] > size)
            throw py::value_error("runs: a run outside the template");
          width += ru[2 * r + 1];
        }
        const py::ssize_t n = ne[0];
        for (py::ssize_t i = 0; i < n; ++i)
          if (st[i] < 0) throw py::value_error("stamps must be >= 0 ns");
        // The column blocks: float64 (n, w) arrays of any strides (views of the block's arrays).
        std::vector<ValueColumns> blocks;
        std::vector<py::array> keep;
        py::ssize_t total = 0;
        for (py::handle item : values) {
          py::array a = py::reinterpret_borrow<py::array>(item);
          if (!py::isinstance<py::array_t<double>>(item) || a.ndim() != 2 || a.shape(0) != n)
            throw py::value_error("values: expected float64 arrays of shape (" + std::to_string(n) + ", k)");
          if (a.shape(1) == 0) continue;
          if (a.strides(0) % 8 != 0 || a.strides(1) % 8 != 0)
            throw py::value_error("values: strides must be whole float64 (a copy: np.ascontiguousarray)");
          keep.push_back(a);
          blocks.push_back({static_cast<const double*>(a.data()), a.shape(1), a.strides(0) / 8, a.strides(1) / 8});
          total += a.shape(1);
        }
        if (total != width)
          throw py::value_error("values: " + std::to_string(total) + " columns, the template takes " +
                                std::to_string(width));
        py::list out(n);
        const unsigned char* t = reinterpret_cast<const unsigned char*>(tp);
        for (py::ssize_t i = 0; i < n; ++i) {
          PyObject* b = PyBytes_FromStringAndSize(nullptr, size);
          if (!b) throw py::error_already_set();
          fill_message(reinterpret_cast<unsigned char*>(PyBytes_AS_STRING(b)), t, std::size_t(size), sa,
                       std::size_t(se[0]), ru, std::size_t(re[0]), st[i], blocks.data(), blocks.size(), i);
          PyList_SET_ITEM(out.ptr(), i, b);
        }
        return out;
      },
      py::arg("template"), py::arg("stamp_at"), py::arg("runs"), py::arg("stamps"), py::arg("values"),
      "N serialized messages (list of bytes): template with stamps [ns] (N,) at stamp_at (int64) and the "
      "float64 columns of values (arrays (N, k) of any strides, in order) in runs (int64 (r, 2): offset, count).");
}
