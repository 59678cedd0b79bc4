#!/usr/bin/env python3
"""Builds the test FMUs of tests/fmu into a directory: each model for FMI 2.0
and FMI 3.0 Model Exchange, as NAME-fmi2.fmu and NAME-fmi3.fmu (gcc and the
standard library only; the FMI headers are in tests/fmu/include).

    python3 scripts/build_test_fmus.py OUTDIR

Prints the paths it wrote. The FMUs are for this machine's platform
(binaries/linux64 for FMI 2, binaries/x86_64-linux for FMI 3)."""

import pathlib
import platform
import subprocess
import sys
import tempfile
import uuid
import zipfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
FMU = ROOT / "tests" / "fmu"
INDICATOR_VR = 1000
TIME_VR = 999

# Per model: its variables (name, value reference, causality, variability,
# start or None), its states as (state, derivative) names, and its number of
# event indicators. Value references are indices into the C model's `v`.
MODELS = {
    "ball": {
        "vars": [
            ("h", 0, "output", "continuous", 1.0),
            ("v", 1, "output", "continuous", 0.0),
            ("der(h)", 2, "local", "continuous", None),
            ("der(v)", 3, "local", "continuous", None),
            ("g", 4, "parameter", "fixed", 9.81),
            ("e", 5, "parameter", "tunable", 0.7, {"min": 0.0, "max": 1.0}),
        ],
        "states": [("h", "der(h)"), ("v", "der(v)")],
        "indicators": 1,
    },
    "stair": {
        "vars": [("counter", 0, "output", "discrete", 0.0)],
        "states": [],
        "indicators": 0,
    },
    "vanderpol": {
        "vars": [
            ("x", 0, "output", "continuous", 2.0),
            ("y", 1, "output", "continuous", 0.0),
            ("der(x)", 2, "local", "continuous", None),
            ("der(y)", 3, "local", "continuous", None),
            ("mu", 4, "parameter", "fixed", 1.0),
        ],
        "states": [("x", "der(x)"), ("y", "der(y)")],
        "indicators": 0,
        "directional": True,
    },
    "scaled": {
        "vars": [
            ("x", 0, "output", "continuous", 2.0, {"nominal": 100.0}),
            ("y", 1, "output", "continuous", 0.0, {"nominal": 100.0}),
            ("der(x)", 2, "local", "continuous", None),
            ("der(y)", 3, "local", "continuous", None),
            ("mu", 4, "parameter", "fixed", 1.0),
        ],
        "states": [("x", "der(x)"), ("y", "der(y)")],
        "indicators": 0,
    },
    "failing": {
        "vars": [
            ("x", 0, "output", "continuous", 0.0),
            ("der(x)", 1, "local", "continuous", None),
        ],
        "states": [("x", "der(x)")],
        "indicators": 0,
    },
    "iteration": {
        "vars": [
            ("x", 0, "output", "continuous", 0.0),
            ("der(x)", 1, "local", "continuous", None),
            ("d", 2, "output", "discrete", 0.0),
        ],
        "states": [("x", "der(x)")],
        "indicators": 1,
    },
    "terminate": {
        "vars": [
            ("x", 0, "output", "continuous", 0.0),
            ("der(x)", 1, "local", "continuous", None),
        ],
        "states": [("x", "der(x)")],
        "indicators": 1,
    },
}


def initial(causality, start):
    if causality == "parameter" or start is not None:
        return "exact"
    return "calculated"


def directional(spec, version):
    """The capability flag of a model that has GetDirectionalDerivative."""
    if not spec.get("directional"):
        return ""
    return ' providesDirectionalDerivative="true"' if version == 2 else ' providesDirectionalDerivatives="true"'


def description_fmi2(name, spec, token):
    index = {v[0]: k + 1 for k, v in enumerate(spec["vars"])}
    state_of = {der: state for state, der in spec["states"]}
    rows = []
    for vname, vr, causality, variability, start, *extra in spec["vars"]:
        bounds = "".join(f' {k}="{v!r}"' for k, v in (extra[0] if extra else {}).items())
        attrs = f'name="{vname}" valueReference="{vr}" causality="{causality}" variability="{variability}"'
        attrs += f' initial="{initial(causality, start)}"'
        real = "<Real" + bounds
        if start is not None:
            real += f' start="{start!r}"'
        if vname in state_of:
            real += f' derivative="{index[state_of[vname]]}"'
        rows.append(f"    <ScalarVariable {attrs}>{real}/></ScalarVariable>")
    outputs = "".join(f'<Unknown index="{index[v[0]]}"/>' for v in spec["vars"] if v[2] == "output")
    derivatives = "".join(f'<Unknown index="{index[der]}"/>' for _, der in spec["states"])
    structure = "  <ModelStructure>\n"
    if outputs:
        structure += f"    <Outputs>{outputs}</Outputs>\n"
    if derivatives:
        structure += f"    <Derivatives>{derivatives}</Derivatives>\n"
    structure += "  </ModelStructure>\n"
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{token}" '
        f'numberOfEventIndicators="{spec["indicators"]}" generationTool="hybridsim test FMUs">\n'
        f'  <ModelExchange modelIdentifier="{name}"{directional(spec, 2)}/>\n'
        "  <ModelVariables>\n" + "\n".join(rows) + "\n  </ModelVariables>\n" + structure + "</fmiModelDescription>\n"
    )


def description_fmi3(name, spec, token):
    vr_of = {v[0]: v[1] for v in spec["vars"]}
    state_of = {der: state for state, der in spec["states"]}
    rows = [f'    <Float64 name="time" valueReference="{TIME_VR}" causality="independent" variability="continuous"/>']
    for vname, vr, causality, variability, start, *extra in spec["vars"]:
        bounds = "".join(f' {k}="{v!r}"' for k, v in (extra[0] if extra else {}).items())
        attrs = f'name="{vname}" valueReference="{vr}" causality="{causality}" variability="{variability}"'
        if causality != "local" or start is not None:
            attrs += f' initial="{initial(causality, start)}"'
        if start is not None:
            attrs += f' start="{start!r}"'
        if vname in state_of:
            attrs += f' derivative="{vr_of[state_of[vname]]}"'
        attrs += bounds
        rows.append(f"    <Float64 {attrs}/>")
    for i in range(spec["indicators"]):
        rows.append(
            f'    <Float64 name="indicator_{i}" valueReference="{INDICATOR_VR + i}" causality="local" variability="continuous"/>'
        )
    structure = "".join(f'    <Output valueReference="{v[1]}"/>\n' for v in spec["vars"] if v[2] == "output")
    structure += "".join(f'    <ContinuousStateDerivative valueReference="{vr_of[der]}"/>\n' for _, der in spec["states"])
    structure += "".join(f'    <EventIndicator valueReference="{INDICATOR_VR + i}"/>\n' for i in range(spec["indicators"]))
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="3.0" modelName="{name}" instantiationToken="{token}" '
        'generationTool="hybridsim test FMUs">\n'
        f'  <ModelExchange modelIdentifier="{name}"{directional(spec, 3)}/>\n'
        "  <ModelVariables>\n" + "\n".join(rows) + "\n  </ModelVariables>\n"
        "  <ModelStructure>\n" + structure + "  </ModelStructure>\n</fmiModelDescription>\n"
    )


def exported_names(version):
    """Every function the version's header exports."""
    header = (FMU / "include" / f"fmi{version}Functions.h").read_text()
    prefix = f"FMI{version}_Export fmi{version}"
    names = []
    for line in header.splitlines():
        line = line.strip()
        if line.startswith(prefix) and line.endswith(";"):
            names.append(line.rstrip(";").split()[-1])
    return names


def defined_names(obj):
    out = subprocess.run(["nm", "--defined-only", "-g", str(obj)], check=True, capture_output=True, text=True).stdout
    return {line.split()[-1] for line in out.splitlines() if line.strip()}


def build(name, version, out_dir, work):
    spec = MODELS[name]
    token = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"hybridsim/{name}/{version}")) + "}"
    flags = [
        f"-DFMI_VERSION={version}",
        f'-DMODEL_FILE="models/{name}.c"',
        f'-DTOKEN="{token}"',
        f"-I{FMU / 'include'}",
        f"-I{FMU}",
        "-O2",
        "-fPIC",
        "-Wall",
        "-Werror",
    ]
    obj = work / f"{name}{version}.o"
    subprocess.run(["gcc", "-c", *flags, str(FMU / "framework.c"), "-o", str(obj)], check=True)
    missing = [f for f in exported_names(version) if f not in defined_names(obj)]
    # Stubs in a file of their own, which includes no header: the symbol is
    # what an importer looks up, and each returns fmiError (3).
    stubs = work / f"stubs{name}{version}.c"
    stubs.write_text("".join(f"int {f}(void) {{ return 3; }}\n" for f in missing))
    platform_dir = "linux64" if version == 2 else f"{platform.machine()}-linux"
    lib = work / f"{name}.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O2", str(obj), str(stubs), "-o", str(lib)], check=True)
    xml = description_fmi2(name, spec, token) if version == 2 else description_fmi3(name, spec, token)
    path = out_dir / f"{name}-fmi{version}.fmu"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", xml)
        z.write(lib, f"binaries/{platform_dir}/{name}.so")
        z.write(FMU / "models" / f"{name}.c", f"sources/{name}.c")
    return path


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out_dir = pathlib.Path(sys.argv[1])
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as work:
        for name in MODELS:
            for version in (2, 3):
                print(build(name, version, out_dir, pathlib.Path(work)))


if __name__ == "__main__":
    main()
