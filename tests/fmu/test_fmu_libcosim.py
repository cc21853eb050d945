"""The FMI 2.0 FMU under a second, independent importer: libcosim (libcosimpy), which loads it
through FMI Library, gives the same results as fmpy and as the reference."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from .fmu_models import H, reference_run, twostate_inputs, twostate_model

libcosim = pytest.importorskip("libcosimpy", reason="libcosimpy is not installed")

N = 10_000


def run_libcosim(path, vr_u, vr_y, vr_g, g, u):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(round(H * 1e9))  # nanoseconds
    slave = CosimLocalSlave(fmu_path=str(path), instance_name="twostate")
    index = execution.add_local_slave(slave)
    override = CosimManipulator.create_override()
    observer = CosimObserver.create_last_value()
    execution.add_manipulator(override)
    execution.add_observer(observer)
    assert execution.real_initial_value(index, vr_g, g)
    ys = []
    for row in u:  # libcosim sets the inputs, steps, then reads the outputs
        assert override.slave_real_values(index, vr_u, list(row))
        assert execution.step()
        ys.append(observer.last_real_values(index, vr_y))
    return np.array(ys)


def run_fmpy(path, vr_u, vr_y, vr_g, g, u):
    md = read_model_description(str(path))
    fmu = FMU2Slave(
        guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="twostate", instanceName="t"
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr_g], [g])
    fmu.exitInitializationMode()
    ys = []
    for k, row in enumerate(u):  # the same call order as libcosim
        fmu.setReal(vr_u, list(row))
        fmu.doStep(k * H, H)
        ys.append(fmu.getReal(vr_y))
    fmu.terminate()
    fmu.freeInstance()
    return np.array(ys)


def test_libcosim_equals_fmpy_and_the_reference(build, capfd):
    path = build("twostate", 2)
    vrs = {v.name: v.valueReference for v in read_model_description(str(path)).modelVariables}
    vr_u = [vrs["u[1]"], vrs["u[2]"], vrs["w"]]
    vr_y = [vrs["y[1]"], vrs["y[2]"], vrs["z"]]
    u = twostate_inputs(N + 1)
    g = 2.0
    cosim = run_libcosim(path, vr_u, vr_y, vrs["g"], g, u[:N])
    fmpy_y = run_fmpy(path, vr_u, vr_y, vrs["g"], g, u[:N])
    assert np.array_equal(cosim, fmpy_y)
    model = twostate_model()
    p = model.default_parameters()
    p[model.variable("g").slice] = g
    # row k: output(x_{k+1}, u_k, p, k+1), i.e. the reference sampled after each step
    ref = reference_run(model, u, p, sample="after")[1:]
    np.testing.assert_allclose(cosim, ref, rtol=1e-12, atol=0)
    assert "[error]" not in capfd.readouterr().err  # FMI Library parsed the model description cleanly
