"""Malformed input through the command line: every case exits 2 with one line naming the key
(or the file), no traceback, and no output written."""

import json
import os
import re
import subprocess
import sys
import tomllib

import pytest
from cli_checks import one_error_line

from teleobs.cli import main
from teleobs.scenarios import preset_path, scenario_keys

GOOD = "paper/nominal"
SHORT = "duration = 0.05\n"  # so that the old code, which ran some of these, ran briefly


def _file(text):
    return ("file", text)


def _set(*pairs):
    return ("set", pairs)


def _urdf(text, n=2):
    """A URDF robot: ``text`` as the URDF file of an ``n``-joint scenario."""
    return ("urdf", (text, n))


def chain_urdf(types, limits=True):
    """A serial arm whose joints have the URDF ``types`` (0.5 m links, 1 kg each), tool frame
    ``tool``."""
    inertia = '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>'
    parts = ['<?xml version="1.0"?>', '<robot name="arm">', '<link name="base"/>']
    parent = "base"
    for i, kind in enumerate(types):
        limit = ('<limit lower="-3" upper="3" effort="100" velocity="10"/>'
                 if limits and kind in ("revolute", "prismatic") else "")
        parts.append(f'<link name="l{i}"><inertial><origin xyz="0.25 0 0"/><mass value="1"/>'
                     f'{inertia}</inertial></link>')
        parts.append(f'<joint name="j{i}" type="{kind}"><parent link="{parent}"/>'
                     f'<child link="l{i}"/><origin xyz="{0.5 if i else 0} 0 0"/>'
                     f'<axis xyz="0 0 1"/>{limit}</joint>')
        parent = f"l{i}"
    parts += ['<link name="tool"/>', f'<joint name="tool_joint" type="fixed"><parent '
              f'link="{parent}"/><child link="tool"/><origin xyz="0.5 0 0"/></joint>',
              "</robot>", ""]
    return "\n".join(parts)


def _mass(value):
    """A two-joint arm whose first link has the mass ``value`` (URDF text)."""
    return chain_urdf(["revolute"] * 2).replace('<mass value="1"/>', f'<mass value="{value}"/>',
                                                1)


def _toml(data, prefix=""):
    """A TOML document of a nested dict of numbers, strings and lists (JSON is their TOML)."""
    values = [f"{k} = {json.dumps(v)}" for k, v in data.items() if not isinstance(v, dict)]
    text = (f"[{prefix}]\n" if prefix and values else "") + "".join(v + "\n" for v in values)
    for k, v in data.items():
        if isinstance(v, dict):
            text += _toml(v, f"{prefix}.{k}" if prefix else k)
    return text


def urdf_scenario(urdf_path, n):
    """The `panda/payload` preset resized for an ``n``-joint arm in ``urdf_path``, as TOML."""
    data = tomllib.loads(preset_path("panda/payload").read_text())

    def resize(v):
        if isinstance(v, list) and len(v) == 7:
            return v[:1] * n
        if isinstance(v, list) and len(v) == 17:  # [q (7), v (7), f (2), θ (1)]
            return v[:1] * n + v[7:8] * n + v[14:]
        return {k: resize(x) for k, x in v.items()} if isinstance(v, dict) else v

    data = resize(data)
    data["duration"] = 0.05
    data["robot"].update(name="", urdf=str(urdf_path), tool_frame="tool")
    data["controller"]["master"]["q_ref"] = []
    return _toml(data)


NEST = 900  # tables or lists nested 900 deep: tomllib itself runs out of stack
DIGITS = "1" * 5000  # beyond Python's int-string limit (4300 digits)
HUGE_INT = "1" + "0" * 400  # an integer; as a float it overflows
DOTTED = "a" + ".a" * 30000  # a dotted key 30,000 levels deep

# (input, what the one-line message must name)
CASES = {
    # TOML syntax errors
    "toml: value missing": (_file("duration = \n"), "not valid TOML"),
    "toml: unclosed list": (_file("[robot]\nq0 = [0.0, 0.0\n"), "not valid TOML"),
    "toml: duplicate key": (_file("dt = 1e-3\ndt = 2e-3\n"), "not valid TOML"),
    "toml: bad table header": (_file("[robot\nq0 = [0.0, 0.0]\n"), "not valid TOML"),
    "toml: not utf-8": (("bytes", b"duration = 1.0 # \xff\xfe\n"), "cannot be read"),
    "toml: nested 900 deep": (_file("duration = " + "[" * NEST + "]" * NEST + "\n"),
                              "nested too deeply"),
    "toml: inline tables 900 deep": (_file("x = " + "{a = " * NEST + "1" + "}" * NEST + "\n"),
                                     "nested too deeply"),
    "toml: 5000-digit integer": (_file(f"seed = {DIGITS}\n"), "more than 4300 digits"),
    "toml: dotted key 30000 deep": (_file(f"{DOTTED} = 1\n"), "a dotted key with 30000 dots"),
    "toml: table 30000 deep": (_file(SHORT + "[robot" + ".kind" * 30000 + "]\n"),
                               "a dotted key with 30000 dots, more than the 64"),
    "toml: table 40 deep under a value": (_file(SHORT + "[robot" + ".kind" * 40 + "]\n"),
                                          "robot.kind = (nested more than 8 levels)"),
    "toml: unknown table 40 deep": (_file(SHORT + "[a" + ".a" * 40 + "]\n"),
                                    "[a]: unknown section"),
    "--set inline table 30000 deep": (_set("robot={" + DOTTED + " = 1}"),
                                      "a dotted key with 30000 dots"),
    "toml: list 300 deep under a key": (_file(SHORT + "[robot]\nq0 = " + "[" * 300 + "]" * 300
                                              + "\n"), "robot.q0 = (nested more than 8"),
    # scenario files that are not files, or too large
    "file: a directory": (("dir", None), "not a regular file (a directory)"),
    "file: a FIFO": (("fifo", None), "not a regular file (a FIFO)"),
    "file: 64 MiB": (("big", 64 << 20), "larger than the 1 MiB limit"),
    # wrong types
    "type: dt text": (_set("dt=fast"), "dt = 'fast': expected a number"),
    "type: seed float": (_set("seed=1.5"), "seed = 1.5: expected an integer"),
    "type: observer number": (_set("observer=3"), "observer = 3"),
    "type: q0 text": (_set("robot.q0=zero"), "robot.q0"),
    "type: gate text": (_set("eaob.gate=high"), "eaob.gate"),
    "type: dropout bool": (_set("sensor.dropout=true"), "sensor.dropout = True: expected a number"),
    "type: section as value": (_file("robot = 3\n"), "robot = 3: expected a table"),
    "type: value as section": (_file("[duration]\nx = 1\n"), "duration"),
    "type: K_mp text": (_set("controller.master.K_mp=stiff"), "controller.master.K_mp"),
    "type: K_sd scalar": (_set("controller.slave.K_sd=40"),
                          "controller.slave.K_sd = 40: expected a list"),
    "type: link lengths scalar": (_set("robot.link_lengths=1.0"),
                                  "robot.link_lengths = 1.0: expected a list"),
    "type: slave K2 bool": (_set("nicosia.slave.K2=true"), "nicosia.slave.K2"),
    "type: robot kind": (_set("robot.kind=scara"), "robot.kind = 'scara'"),
    "type: observer unknown": (_set("observer=kalman"), "observer = 'kalman': expected one of"),
    "type: environment kind": (_set("environment.kind=sprung"), "did you mean 'spring'"),
    "type: backend typo": (_set("model.backend=pinochio"), "did you mean 'pinocchio'"),
    "type: discretisation": (_set("eaob.discretisation=euler"),
                             "eaob.discretisation = 'euler': expected one of"),
    # wrong lengths
    "length: theta": (_set("robot.theta=[1.0]"), "robot.theta = [1.0]: expected 2 numbers"),
    "length: q0": (_set("robot.q0=[0.0, 0.0, 0.0]"), "robot.q0"),
    "length: Q diagonal": (_set("eaob.master.Q=[1,1,1,1,1,1,1]"),
                           "eaob.master.Q = [1, 1, 1, 1, 1, 1, 1]: expected 8 diagonal entries"),
    "length: R diagonal": (_set("eaob.slave.R=[1e-7,1e-7,1e-7]"), "eaob.slave.R"),
    "length: K_sp": (_set("controller.slave.K_sp=[400.0]"), "controller.slave.K_sp"),
    "length: ragged matrix": (_set("eaob.master.R=[[1e-7, 0.0], [0.0]]"), "eaob.master.R"),
    "length: R 2×3": (_set("eaob.master.R=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]"),
                      "eaob.master.R = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]: expected a 2×2 matrix"),
    "length: K_mc": (_set("controller.master.K_mc=[1, 2, 3]"),
                     "controller.master.K_mc = [1, 2, 3]: expected 2 numbers"),
    "length: planar gravity in 3-D": (_set("robot.gravity=[0.0, 0.0, -9.81]"), "robot.gravity"),
    "length: rest": (_set("environment.rest=[1.0]"), "environment.rest"),
    "length: K_mic": (_set("controller.master.K_mic=[1.4]"), "controller.master.K_mic"),
    "length: q_ref": (_set("controller.master.q_ref=[0.0]"), "controller.master.q_ref"),
    "text: q_ref": (_set("controller.master.q_ref=begin"),
                    "controller.master.q_ref = 'begin': expected \"start\""),
    "negative K_tc": (_set("controller.master.K_tc=-0.02"), "controller.master.K_tc"),
    "unknown law": (_set("controller.master.law=cartesian"), "controller.master.law"),
    "negative task gain": (_set("controller.master.K_tic=-0.3"), "controller.master.K_tic"),
    "zero DLS damping": (_set("controller.master.dls_damping=0"),
                         "controller.master.dls_damping"),
    "NaN task speed": (_set("controller.master.task_speed=nan"),
                       "controller.master.task_speed"),
    "task law over waves": (_set("controller.master.law=task", "channel.method=wave"),
                            "controller.master.law = 'task': needs the slave's"),
    "length: P0 matrix": (_set("eaob.master.P0=[[1.0, 0.0], [0.0, 1.0]]"), "eaob.master.P0"),
    "length: master f0": (_set("eaob.master.f0=[0.0, 0.0, 0.0]"), "eaob.master.f0"),
    "length: slave K1": (_set("nicosia.slave.K1=[20.0]"), "nicosia.slave.K1"),
    # NaN and inf
    "nan: dt": (_set("dt=nan"), "dt = nan: must be finite"),
    "inf: duration": (_set("duration=inf"), "duration = inf: must be finite"),
    "nan: amplitude": (_set("operator.amplitude=[1.0, nan]"),
                       "operator.amplitude = [1.0, nan]: must be finite"),
    "inf: Q entry": (_set("eaob.slave.Q=[1,1,1,1,inf,1,1,1]"), "eaob.slave.Q"),
    "nan: noise variance": (_set("sensor.noise_variance=nan"), "sensor.noise_variance"),
    "inf: link length": (_set("robot.link_lengths=[1e400, 1.0]"), "robot.link_lengths"),
    "nan: v0": (_set("robot.v0=[nan, 0.0]"), "robot.v0"),
    "inf: K_md": (_set("controller.master.K_md=[inf, 200.0]"), "controller.master.K_md"),
    "nan: slave f0": (_set("eaob.slave.f0=[nan, 0.0]"), "eaob.slave.f0"),
    "nan: max innovation": (_set("limits.max_innovation=nan"), "limits.max_innovation"),
    # integers beyond what Python converts
    "int: 400 zeros for a float": (_set(f"duration={HUGE_INT}"), "duration = (an integer of"),
    "int: 400 zeros in a file": (_file(f"[environment]\nstiffness = {HUGE_INT}\n"),
                                 "environment.stiffness = (an integer of about 401 digits)"),
    "int: 5000 digits": (_set(f"seed={DIGITS}"), "an integer has more than 4300 digits"),
    # zero or negative periods and variances
    "zero dt": (_set("dt=0"), "dt = 0: must be > 0"),
    "negative dt": (_set("dt=-1e-3"), "dt = -0.001"),
    "zero duration": (_set("duration=0"), "duration = 0: must be > 0"),
    "negative duration": (_set("duration=-5"), "duration = -5: must be > 0"),
    "negative seed": (_set("seed=-1"), "seed = -1: must be >= 0"),
    "negative stiffness": (_set("environment.stiffness=-1"),
                           "environment.stiffness = -1: must be >= 0"),
    "negative noise variance": (_set("sensor.noise_variance=-1e-5"),
                                "sensor.noise_variance = -1e-05: must be >= 0"),
    "zero R": (_set("eaob.master.R=[0.0, 1e-7]"), "eaob.master.R = [0.0, 1e-07]: must be > 0"),
    "negative R": (_set("eaob.master.R=[-1e-7, 1e-7]"),
                   "eaob.master.R = [-1e-07, 1e-07]: must be > 0"),
    "negative P0": (_set("eaob.slave.P0=[1,1,1,1,1,1,1,-1]"),
                    "eaob.slave.P0 = [1, 1, 1, 1, 1, 1, 1, -1]: must be >= 0"),
    "negative Q": (_set("eaob.master.Q=[1,1,1,1,-0.3,1,1,1]"), "eaob.master.Q"),
    "zero substeps": (_set("eaob.substeps=0"), "eaob.substeps"),
    "theta_min above θ̂(0)": (_set("eaob.theta_min=[0.1,5.0]"),
                             "eaob.theta_min = [0.1, 5.0]: above the initial θ̂"),
    "theta_max below θ̂(0)": (_set("eaob.theta_max=[0.5,5.0]"),
                             "eaob.theta_max = [0.5, 5.0]: below the initial θ̂"),
    "zero nicosia substeps": (_set("nicosia.substeps=0"), "nicosia.substeps"),
    "zero plant substeps": (_set("plant.substeps=0"), "plant.substeps = 0: must be > 0"),
    "zero bandwidth": (_set("operator.bandwidth=0"), "operator.bandwidth"),
    "negative K_mc": (_set("controller.master.K_mc=[-0.5, 0.5]"), "controller.master.K_mc"),
    "zero K1": (_set("nicosia.master.K1=[0.0, 20.0]"), "nicosia.master.K1"),
    "negative K2": (_set("nicosia.master.K2=[-200.0, 200.0]"), "nicosia.master.K2"),
    "zero singular threshold": (_set("cartesian.singular_threshold=0"),
                                "cartesian.singular_threshold"),
    "a key of an older teleobs": (_set("nicosia.singular_threshold=0.05"),
                                  "nicosia.singular_threshold = 0.05: moved to "
                                  "cartesian.singular_threshold"),
    "unknown cartesian map": (_set("cartesian.map=pinv"), "cartesian.map = 'pinv'"),
    "negative slave theta": (_set("robot.slave_theta=[1.0, -2.0]"), "robot.slave_theta"),
    "negative theta": (_set("robot.theta=[1.0, -2.0]"), "robot.theta = [1.0, -2.0]: must be > 0"),
    "zero theta scale": (_set("model.theta_scale=0"), "model.theta_scale"),
    "zero max speed": (_set("limits.max_speed=0"), "limits.max_speed"),
    "negative max force": (_set("limits.max_force=-1"), "limits.max_force"),
    # matrices
    "matrix: R not symmetric": (_set("eaob.master.R=[[1.0, 0.5], [0.0, 1.0]]"),
                                "eaob.master.R = [[1.0, 0.5], [0.0, 1.0]]: matrix is not "
                                "symmetric"),
    "matrix: R indefinite": (_set("eaob.master.R=[[1.0, 2.0], [2.0, 1.0]]"),
                             "eaob.master.R = [[1.0, 2.0], [2.0, 1.0]]: matrix is not positive "
                             "definite"),
    "matrix: P0 indefinite": (_set("eaob.slave.P0=" + str(
        [[1.0 if i == j else (2.0 if {i, j} == {0, 1} else 0.0) for j in range(8)]
         for i in range(8)])), "eaob.slave.P0"),
    "matrix: Q not square": (_set("eaob.master.Q=[[1.0, 0.0], [0.0, 1.0]]"), "eaob.master.Q"),
    # unknown keys and presets
    "unknown key": (_set("environment.stifness=3"), "environment.stifness = 3: unknown key (did "
                                                  "you mean 'environment.stiffness'?)"),
    "unknown key, a prefix of a real one": (_set("sensor.noise=1e-5"),
                                            "unknown key (did you mean 'sensor.noise_variance'?)"),
    "--set unknown section": (_set("eaob.mastr.R=[1e-7, 1e-7]"),
                              "unknown key: no section 'eaob.mastr' (did you mean 'eaob.master'?)"),
    "unknown top-level key": (_file("seeds = 3\n"), "seeds"),
    "unknown section": (_file("[sensors]\nnoise_variance = 1e-5\n"), "sensors"),
    "unknown preset": (("preset", "paper/nominl"),
                       "unknown preset 'paper/nominl' (did you mean 'paper/nominal'?)"),
    "missing file": (("preset", "no/such/file.toml"),
                     "scenario file 'no/such/file.toml' does not exist"),
    "malformed --set": (_set("duration"), "duration"),
    "dotted --set key 30000 deep": (_set(f"{DOTTED}=1"), "unknown key: no section 'a'"),
    "dotted --set key through a value": (_set("robot.kind" + ".kind" * 30000 + "=1"),
                                         "(robot.kind is a value, not a section)"),
    "--set value nested 900 deep": (_set("robot.q0=" + "[" * NEST + "]" * NEST),
                                    "robot.q0 = '[[[["),
    # one --set, one key; printable text only
    "--set with a second line": (_set("duration=0.05\nseed=3"),
                                 "duration = '0.05\\nseed=3': control character U+000A (line "
                                 "feed) is not allowed (one --set holds one KEY=VALUE)"),
    "--set with a carriage return": (_set("duration=0.05\rseed=3"),
                                     "duration = '0.05\\rseed=3': control character U+000D"),
    "--set name with a tab": (_set("duration=0.05", "name=a\tb"),
                              "name = 'a\\tb': control character U+0009 (tab)"),
    "--set name with NUL": (_set("duration=0.05", "name=a\x00b"),
                            "name = 'a\\x00b': control character U+0000 (NUL)"),
    "--set name with a lone surrogate": (_set("duration=0.05", "name=\ud800"),
                                         "name = '\\ud800': lone surrogate U+D800"),
    "--set name with DEL": (_set("duration=0.05", "name=a\x7fb"),
                            "name = 'a\\x7fb': control character U+007F"),
    "--set name with a byte that is not UTF-8": (_set("duration=0.05", "name=run\udcff"),
                                                 "byte 0xff is not valid UTF-8"),
    "--set urdf with ESC": (_set("duration=0.05", "robot.urdf=a\x1b[2Jb.urdf"),
                            "robot.urdf = 'a\\x1b[2Jb.urdf': control character U+001B"),
    "--set a URDF hash without a URDF": (_set("duration=0.05", "robot.urdf_sha256=" + "0" * 64),
                                         "robot.urdf_sha256 = '000"),
    "file: description with ESC": (_file(SHORT + 'description = "a\\u001b[31mb"\n'),
                                   "description = 'a\\x1b[31mb': control character U+001B"),
    "file: tool frame with NUL": (_file(SHORT + '[robot]\ntool_frame = "tool\\u0000"\n'),
                                  "robot.tool_frame = 'tool\\x00'"),
    "file: name with a line separator": (_file(SHORT + 'name = "a\\u2028b"\n'),
                                         "name = 'a\\u2028b': line separator U+2028 is not"),
    # values valid alone, meaningless together
    "run shorter than a sample": (_set("dt=20"), "duration = 10: shorter than one sample "
                                                 "period (dt = 20 s)"),
    "settle window longer than the run": (_set("duration=2", "limits.settle_window=5"),
                                          "limits.settle_window = 5: longer than the run "
                                          "(duration = 2 s)"),
    "normal for a spring": (_set("environment.normal=[1.0, 0.0]"),
                            "environment.normal = [1.0, 0.0]: only for environment.kind = "
                            "'wall'"),
    "shipped robot name for planar2r": (_set("robot.name=panda"),
                                        "robot.name = 'panda': only for robot.kind = 'urdf'"),
    "task axes for planar2r": (_set("robot.task_axes=[0, 1]"),
                               "robot.task_axes = [0, 1]: only for robot.kind = 'urdf'"),
    "payload offset for planar2r": (_set("robot.payload_offset=[0.0, 0.0, 0.1]"),
                                    "robot.payload_offset = [0.0, 0.0, 0.1]: only for"),
    "link lengths for a URDF robot": (("preset-set", ("panda/payload",
                                                      "robot.link_lengths=[0.5, 0.5]")),
                                      "robot.link_lengths = [0.5, 0.5]: only for robot.kind = "
                                      "'planar2r'"),
    # absurd sizes and the memory bound
    "absurd duration": (_set("duration=1e9"), "duration = 1e+09: 1e+12 samples",
                        "(limits.max_samples = 5000000 allows about"),
    "absurd substeps": (_set("plant.substeps=1000000000000"), "plant.substeps"),
    "absurd seed": (_set("seed=100000000000000000000"), "seed"),
    "more samples than limits.max_samples": (_set("limits.max_samples=1000"),
                                             "(limits.max_samples = 1000 allows about"),
    "zero max samples": (_set("limits.max_samples=0"), "limits.max_samples = 0: must be > 0"),
    "a billion EAOB substeps": (_set("eaob.substeps=1000000000"),
                                "eaob.substeps = 1000000000: 1e+13 integration steps"),
    "a million plant substeps": (_set("plant.substeps=1000000"),
                                 "plant.substeps = 1000000: 1e+10 integration steps"),
    "zero max steps": (_set("limits.max_steps=0"), "limits.max_steps = 0: must be > 0"),
    "excitation window of 1e6 s": (_set("limits.excitation_window=1e6"),
                                   "limits.excitation_window = 1e+06: longer than the run"),
    "settle window within a sample": (_set("limits.settle_window=1e-9"),
                                      "limits.settle_window = 1e-09: shorter than one sample"),
    "q0 of 1e300": (_set("robot.q0=[1e300, 0.0]"), "robot.q0 = [1e+300, 0.0]: beyond"),
    "v0 above the speed limit": (_set("robot.v0=[0.0, 1e4]"),
                                 "robot.v0 = [0.0, 10000.0]: faster than limits.max_speed"),
    # faults, gate and limits
    "dropout of one": (_set("sensor.dropout=1.0"), "sensor.dropout"),
    "negative dropout": (_set("sensor.dropout=-0.1"), "sensor.dropout"),
    "outlier probability above one": (_set("sensor.outlier_probability=2"),
                                      "sensor.outlier_probability"),
    "outliers without noise": (_set("sensor.outlier_probability=0.01"),
                               "sensor.outlier_probability"),
    "negative resolution": (_set("sensor.resolution=-1e-4"), "sensor.resolution"),
    "zero outlier scale": (_set("sensor.outlier_scale=0"), "sensor.outlier_scale"),
    "gate zero": (_set("eaob.gate=0"), "eaob.gate"),
    "gate above one": (_set("eaob.gate=1.5"), "eaob.gate"),
    "zero failed samples": (_set("limits.max_failed_samples=0"), "limits.max_failed_samples"),
    "negative settle tolerance": (_set("limits.settle_tolerance=-1"), "limits.settle_tolerance"),
    "negative damping": (_set("cartesian.damping=-0.05"), "cartesian.damping"),
    # the impedance operator
    "unknown operator": (_set("operator.kind=robot"), "operator.kind"),
    "negative hand stiffness": (_set("operator.stiffness=-1"), "operator.stiffness"),
    "NaN hand damping": (_set("operator.damping=nan"), "operator.damping"),
    "negative hand mass": (_set("operator.mass=-0.5"), "operator.mass"),
    "short waypoint": (_set("operator.path=[[0.0,1.0]]"), "operator.path"),
    # the channel
    "unknown profile": (_set("channel.profile=interplanetary"), "channel.profile"),
    "negative delay": (_set("channel.delay=-0.01"), "channel.delay = -0.01"),
    "three delays": (_set("channel.delay=[0.1,0.2,0.3]"), "channel.delay"),
    "NaN jitter": (_set("channel.jitter=nan"), "channel.jitter"),
    "unknown jitter model": (_set("channel.jitter_model=pareto"), "channel.jitter_model"),
    "loss of one": (_set("channel.loss=1"), "channel.loss"),
    "unknown loss model": (_set("channel.loss_model=markov"), "channel.loss_model"),
    "burst shorter than a packet": (_set("channel.burst_length=0.5"), "channel.burst_length"),
    "unknown order": (_set("channel.order=lifo"), "channel.order"),
    "negative buffer": (_set("channel.buffer=-1"), "channel.buffer"),
    "unknown missing policy": (_set("channel.missing=repeat"), "channel.missing"),
    "unknown method": (_set("channel.method=smith"), "channel.method"),
    "zero wave impedance": (_set("channel.wave_impedance=[0.0,1.0]"), "channel.wave_impedance"),
    "one wave impedance for two joints": (_set("channel.wave_impedance=[1.0]"),
                                          "channel.wave_impedance"),
    "negative damper limit": (_set("channel.max_damping=-1"), "channel.max_damping"),
    # keys that do not apply to the method, model or law chosen
    "bursts of a Bernoulli loss": (_set("channel.burst_length=3"),
                                   "channel.burst_length = 3.0: only for channel.loss_model"),
    "normal jitter without jitter": (_set("channel.jitter_model=normal"),
                                     "channel.jitter_model = 'normal': only for"),
    "wave impedance without waves": (_set("channel.wave_impedance=[0.5,0.5]"),
                                     "channel.wave_impedance = [0.5, 0.5]: only for"),
    "damper limit of waves": (_set("channel.method=wave", "channel.max_damping=0.1"),
                              "channel.max_damping = 0.1: only for channel.method = 'tdpa'"),
    "hand stiffness of a force": (_set("operator.stiffness=300"),
                                  "operator.stiffness = 300.0: only for operator.kind"),
    "task gain of the joint law": (_set("controller.master.K_tc=0.1"),
                                   "controller.master.K_tc = 0.1: only for"),
    "cut-off of an observer source": (_set("momentum.velocity_cutoff=20"),
                                      "momentum.velocity_cutoff = 20.0: only for"),
    # the ESO and the joint-torque to force map
    "EAOB order 4": (_set("eaob.order=4"), "eaob.order = 4: must be 1, 2 or 3"),
    "zero UKF spread": (_set("ukf.alpha=0"), "ukf.alpha"),
    "negative UKF beta": (_set("ukf.beta=-1"), "ukf.beta"),
    "UKF kappa that leaves no spread": (_set("observer=eaob-ukf", "ukf.kappa=-9"),
                                        "ukf.kappa = -9"),
    "UKF of order 2": (_set("observer=eaob-ukf", "eaob.order=2"), "eaob.order = 2"),
    "UKF with a singular prior": (
        _set("observer=eaob-ukf", "eaob.slave.P0=[1e-4,1e-4,1e-4,1e-4,5,5,5,0]"),
        "eaob.slave.P0"),
    "unknown EAOB form": (_set("eaob.form=cholesky"), "eaob.form = 'cholesky': expected one of"),
    "square root of a singular prior": (
        _set("eaob.form=sqrt", "eaob.master.P0=[1e-4,1e-4,1e-4,1e-4,5,5,0,5]"),
        "eaob.master.P0 = (0.0001, 0.0001, 0.0001, 0.0001, 5.0, 5.0, 0.0, 5.0): eaob.form = 'sqrt' "
        "needs it positive definite"),
    "ESO order 3": (_set("eso.order=3"), "eso.order = 3: must be 1 or 2"),
    "zero ESO bandwidth": (_set("eso.bandwidth=0"), "eso.bandwidth"),
    "no ESO substeps": (_set("eso.substeps=0"), "eso.substeps"),
    # the momentum observer
    "momentum order 3": (_set("momentum.order=3"), "momentum.order = 3: must be 1 or 2"),
    "zero momentum gain": (_set("momentum.gain=0"), "momentum.gain"),
    "unknown momentum discretisation": (_set("momentum.discretisation=rk4"),
                                        "momentum.discretisation"),
    "unknown velocity source": (_set("momentum.velocity_source=psychic"),
                                "momentum.velocity_source"),
    "zero velocity cut-off": (_set("momentum.velocity_cutoff=0"), "momentum.velocity_cutoff"),
    # the super-twisting observer
    "zero STA alpha": (_set("sta.master.alpha=0"), "sta.master.alpha"),
    "negative STA lambda": (_set("sta.slave.lam=-1"), "sta.slave.lam"),
    "zero STA master lambda": (_set("sta.master.lam=0"), "sta.master.lam"),
    "NaN STA slave alpha": (_set("sta.slave.alpha=nan"), "sta.slave.alpha"),
    "STA alpha as a vector": (_set("sta.master.alpha=[25,25]"), "sta.master.alpha"),
    "zero STA cut-off": (_set("sta.cutoff=0"), "sta.cutoff"),
    "no STA substeps": (_set("sta.substeps=0"), "sta.substeps"),
    "zero J threshold": (_set("cartesian.singular_threshold=0"),
                                "cartesian.singular_threshold"),
    "negative J damping": (_set("cartesian.damping=-0.1"), "cartesian.damping"),
    "negative drift correction": (_set("channel.drift_correction=-0.1"),
                                  "channel.drift_correction"),
    "drift correction without waves": (_set("channel.method=tdpa",
                                            "channel.drift_correction=0.1"),
                                       "channel.drift_correction = 0.1: only for"),
    "drift correction within a sample": (_set("channel.method=wave",
                                              "channel.drift_correction=1e-4"),
                                         "shorter than one sample period"),
    "NaN oscillation limit": (_set("limits.oscillation=nan"), "limits.oscillation"),
    "zero excitation window": (_set("limits.excitation_window=0"), "limits.excitation_window"),
    "negative excitation threshold": (_set("limits.excitation_threshold=-1"),
                                      "limits.excitation_threshold"),
    # URDF robots
    "urdf: prismatic joint": (_urdf(chain_urdf(["revolute", "prismatic"])),
                              "robot.urdf = '", "joint 'j1' is prismatic; only revolute"),
    "urdf: continuous joint": (_urdf(chain_urdf(["revolute", "continuous"])),
                               "joint 'j1' is continuous; only revolute"),
    "urdf: floating joint": (_urdf(chain_urdf(["floating", "revolute"])),
                             "joint 'j0' is floating; only revolute"),
    "urdf: 100 joints": (_urdf(chain_urdf(["revolute"] * 100), 100),
                         "100 joints, more than the 64"),
    "urdf: 1100 joint elements": (_urdf(chain_urdf(["fixed"] * 1100)),
                                  "1101 joint elements, more than the 1024"),
    "urdf: revolute without limits": (_urdf(chain_urdf(["revolute"] * 2, limits=False)),
                                      "not a URDF Pinocchio can read: Joint [j0] is of type "
                                      "REVOLUTE but it does not specify limits"),
    "urdf: mass nan": (_urdf(_mass("nan")), "mass [nan] is not a float; Could not parse "
                                            "inertial element for Link"),
    "urdf: negative mass": (_urdf(_mass("-1")), "link 'l0': mass -1 kg, below 0"),
    "urdf: not XML": (_urdf("this is not a robot\n"), "not a URDF Pinocchio can read"),
    "urdf: 17 MiB": (_urdf(17 << 20), "larger than the 16 MiB limit"),
    "urdf: a directory": (_urdf("dir"), "not a regular file (a directory)"),
    "urdf: a FIFO": (_urdf("fifo"), "not a regular file (a FIFO)"),
}


def _special(path, kind):
    """Make ``path`` a directory, a FIFO or a sparse file of ``kind`` bytes."""
    if kind == "dir":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    else:
        with open(path, "wb") as f:
            f.truncate(kind)


def _argv(case, tmp_path):
    """The command line of a case, its output directory, and the input files it made."""
    kind, payload = case
    out = tmp_path / "out"
    if kind == "set":
        sets = [a for pair in payload for a in ("--set", pair)]
        return ["run", GOOD, *sets, "--out", str(out)], out
    if kind == "preset":
        return ["run", payload, "--out", str(out)], out
    if kind == "preset-set":
        return ["run", payload[0], "--set", payload[1], "--out", str(out)], out
    path = tmp_path / "bad.toml"
    if kind == "urdf":
        text, n = payload
        urdf = tmp_path / "arm.urdf"
        if isinstance(text, str) and text not in ("dir", "fifo"):
            urdf.write_text(text)
        else:
            _special(urdf, text)
        path.write_text(urdf_scenario(urdf, n))
    elif kind == "bytes":
        path.write_bytes(payload)
    elif kind == "file":
        path.write_text(payload)
    else:
        _special(path, {"dir": "dir", "fifo": "fifo"}.get(kind, payload))
    return ["run", str(path), "--out", str(out)], out


INPUTS = {"bad.toml", "arm.urdf"}


def test_every_scenario_key_has_a_malformed_case(tmp_path, capsys):
    """Every key `teleobs keys` lists is the key that some case's error line refuses
    (``teleobs: error: KEY = …``), so a new key needs a case here. Judged on the errors the
    cases really give, not on the text of the table: a key merely named in another key's
    message (``only for environment.kind = 'wall'``) does not count."""
    assert main(["keys", "--markdown"]) == 0
    listed = re.findall(r"^\| `([^`]+)` \|", capsys.readouterr().out, flags=re.M)
    assert listed == [key for key, *_ in scenario_keys()]  # the table is the key registry
    refused = set()
    for i, (case, *_) in enumerate(CASES.values()):
        (tmp_path / str(i)).mkdir()
        assert main(_argv(case, tmp_path / str(i))[0]) == 2
        found = re.match(r"teleobs: error: ([\w.]+) = ", capsys.readouterr().err)
        if found:
            refused.add(found.group(1))
    assert [key for key in listed if key not in refused] == []


def test_the_urdf_cases_fail_for_their_reason(tmp_path):
    """The scenario the URDF cases use loads with a good URDF: only the URDF is wrong."""
    from teleobs.scenarios import load_scenario

    urdf = tmp_path / "arm.urdf"
    urdf.write_text(chain_urdf(["revolute", "revolute"]))
    (tmp_path / "good.toml").write_text(urdf_scenario(urdf, 2))
    sc = load_scenario(tmp_path / "good.toml")
    assert len(sc.robot.q0) == 2 and sc.robot.urdf == str(urdf)


@pytest.mark.parametrize("name", list(CASES))
def test_malformed_input_is_rejected_cleanly(name, tmp_path, capsys):
    case, *named = CASES[name]
    argv, out = _argv(case, tmp_path)
    assert main(argv) == 2
    captured = capsys.readouterr()
    one_error_line(captured.err, *named)
    assert captured.out == ""
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name not in INPUTS] == []


@pytest.mark.parametrize("name", ["toml: duplicate key", "nan: dt", "negative dt",
                                  "matrix: R indefinite", "urdf: revolute without limits"])
def test_malformed_input_in_a_real_process(name, tmp_path):
    """Through the console script's entry point (``python -m teleobs``, what ``teleobs``
    runs); also nothing on the process's stderr from C++ (Pinocchio's URDF parser prints
    there)."""
    case, *named = CASES[name]
    argv, out = _argv(case, tmp_path)
    proc = subprocess.run([sys.executable, "-m", "teleobs", *argv], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2
    one_error_line(proc.stderr, *named)
    assert proc.stdout == "" and not out.exists()


def test_a_byte_that_is_not_utf8_on_the_command_line(tmp_path):
    """A real invalid UTF-8 byte in argv (Python hands it over as a lone surrogate) is refused
    before the run, not when scenario.toml is written after it."""
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "teleobs.cli", "run", GOOD, "--set",
                           "duration=0.05", b"--set", b"name=caf\xe9", "--out", str(out)],
                          capture_output=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.decode("utf-8").strip().splitlines()
    assert lines == ["teleobs: error: name = 'caf\\udce9': byte 0xe9 is not valid UTF-8"]
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_a_urdf_chain_of_5000_joints_is_refused_before_pinocchio_reads_it(tmp_path):
    """Pinocchio recurses along the chain: 5,000 joints crash the process (SIGSEGV)."""
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(chain_urdf(["revolute"] * 5000))
    (tmp_path / "bad.toml").write_text(urdf_scenario(urdf, 2))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "teleobs.cli", "run", str(tmp_path / "bad.toml"),
                           "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.returncode
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("teleobs: error: robot.urdf = "), lines
    assert lines[0].endswith(": 5001 joint elements, more than the 1024 teleobs reads")
    assert not out.exists()
