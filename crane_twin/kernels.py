"""The model's compiled core: one C++17 implementation, bound to Python by pybind11.

Every compiled function a run calls is reached through this module
(``kernels.advance_block(model, data, ...)``, ``kernels.sos_decimate(...)``, ...).
The sources are the headers in ``crane_twin/model/core/``, one job each, as
Pinocchio keeps one algorithm per file:

=================  ==========================================================
``model.hpp``      :class:`Model` (the constant numbers of a load case) and
                   :class:`Data` (one evaluation's scratch)
``spatial.hpp``    rotations, motion axes, compact spatial inertias
``kinematics.hpp`` the nine bodies' world frames and the 19 motion axes
``supports.hpp``   the base and seat spring-dampers
``friction.hpp``   LuGre and the joints' normal loads
``linalg.hpp``     Cholesky factorisation and solves of the mass-matrix blocks
``dynamics.hpp``   RNEA bias, CRBA, reactions, the friction loop, energy
``outputs.hpp``    per-step reactions, point accelerations, orientations
``integrator.hpp`` RK4 over a block of steps
``decimate.hpp``   the anti-alias decimator's second-order sections
``stream.hpp``     the simulator node's block: RK4 steps, then its streams' decimators
``setpoints.hpp``  quintic Hermite setpoints from trajectory knots
``messages.hpp``   serialized messages of one fixed layout from arrays
``bindings.cpp``   the Python module ``crane_twin._core``
=================  ==========================================================

setuptools' ``build_ext`` compiles them when the package is installed
(``pip install -e .``, the Makefile's venv step, colcon). A checkout that
was never built fails here with one line saying how to build it.
:data:`BUILD_ID` names what the loaded module was built from (a hash of
the sources and compiler flags), for cache keys of results computed by it.
"""
try:
    from crane_twin._core import (
        BUILD_ID,
        STATE_SIZE,
        Data,
        Model,
        StreamBlocks,
        advance_block,
        dynamics,
        energy,
        evaluate_knots,
        evaluate_state,
        fill_messages,
        frames,
        kinematics_and_bias,
        lugre_advance,
        lugre_stage,
        prescribed_motion,
        quaternion,
        sos_decimate,
        spring_pulled_mass,
    )
except ImportError as exc:  # the extension is not built (a fresh checkout on PYTHONPATH) or not for this Python
    raise ImportError(f"crane_twin's compiled model core is not built ({exc}); build it with "
                      "`pip install -e .` or `python setup.py build_ext --inplace`") from None

__all__ = ["BUILD_ID", "STATE_SIZE", "Data", "Model", "StreamBlocks", "advance_block", "dynamics", "energy", "evaluate_knots",
           "evaluate_state", "fill_messages", "frames", "kinematics_and_bias", "lugre_advance", "lugre_stage",
           "prescribed_motion", "quaternion", "sos_decimate", "spring_pulled_mass"]
