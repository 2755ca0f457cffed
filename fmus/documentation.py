"""documentation/index.html of each FMU, written from the same declarations as the XML."""

from html import escape

HOST_REQUIREMENTS = """
<h2>What a host needs to run this FMU</h2>
<p>This is a <a href="https://github.com/NTNU-IHB/PythonFMU">pythonfmu</a> 0.7.0
co-simulation FMU: its binary (<code>binaries/linux64/*.so</code>,
<code>binaries/win64/*.dll</code>) runs the Python code in <code>resources/</code> in an
embedded CPython 3 interpreter.</p>
<ul>
<li>The CPython shared library must be loaded in the host process with its symbols
global. Python hosts (FMPy, PyFMI, this project's orchestrator) already have it; a C/C++
host such as OMSimulator or libcosim needs, for example,
<code>LD_PRELOAD=libpython3.11.so</code> on Linux.</li>
<li>No Python package is needed beyond the standard library: the FMU carries its own
copy of pythonfmu and of the model equations (package <code>{core}</code>, named by a
hash of its content and of this FMU's script, so that FMUs built from different
versions, or different FMUs, never share a module in one process). The equations use
<code>math</code> only, not numpy.</li>
<li>All pythonfmu FMUs in one process share one interpreter and its GIL: run parallel
simulations in separate processes, not threads.</li>
<li>A Python exception inside the FMU becomes an fmi2Fatal status; its message reaches
the host only through the logger callback, so turn logging on
(<code>loggingOn=fmi2True</code>). A parameter value the law cannot take is refused in
fmi2ExitInitializationMode with a logged reason.</li>
<li>The FMU has <code>canHandleVariableCommunicationStepSize</code>{rk4}</li>
</ul>
"""

#: HOST_REQUIREMENTS' ending for an FMU with an ``internal_step``, and without
RK4, NO_RK4 = ("; inside a step it integrates with fixed-step RK4 (see "
               "<code>internal_step</code>) with inputs held.", ".")

#: for the FMUs that have the ``kernel`` parameter
KERNEL_SECTION = """
<h2>Compiled and Python kernels (parameter <code>kernel</code>)</h2>
<p>Each communication step (every RK4 substep, the input ramp, the law or the
dynamics) and each evaluation of the outputs is one call of a kernel. With
<code>kernel = "compiled"</code> (the default) that is a C99 function in
<code>binaries/&lt;platform&gt;/astftsmc_kernels_&lt;hash&gt;</code>, compiled when the
FMU was built (without contraction or fast-math) and called through
<code>ctypes</code>; with <code>kernel = "python"</code> it is the readable Python
reference (<code>astftsmc.step_kernels</code> in <code>resources/</code>). The two give
the same numbers (bit for bit where measured). If the compiled library is missing or
cannot be loaded on this platform the FMU logs one warning naming the reason and the
path when initialization ends, and runs the Python kernel. Any other value of
<code>kernel</code> is refused in fmi2ExitInitializationMode.</p>
"""


NATIVE_HOST_REQUIREMENTS = """
<h2>What a host needs to run this FMU</h2>
<p>This is the native build of the model: a plain FMI {fmi} co-simulation FMU whose
binary (<code>binaries/&lt;platform&gt;/</code>) is C99 and libm only, compiled from the
C sources in <code>sources/</code> (a generic FMI {fmi} wrapper around the project's
compiled kernels and a table generated from the same declarations as the pythonfmu
FMU of the same name). No Python is needed in the host: any FMI {fmi} importer loads
it. <code>fmpy compile</code> (or any FMI {fmi} source-FMU importer, with
<code>sources/buildDescription.xml</code>{source_files}) builds the binary for another
platform.</p>
<ul>
<li>Every instance is independent (no globals); instances may run in parallel threads.</li>
<li>{state} and state serialization are supported.</li>
<li>A parameter value the law cannot take is refused in {p}ExitInitializationMode
({p}Error) with each reason logged, the same reasons as the pythonfmu FMU gives;
turn logging on (<code>loggingOn={p}True</code>) to receive them.</li>
<li>The FMU has <code>canHandleVariableCommunicationStepSize</code>; inside a step it
integrates with fixed-step RK4 (see <code>internal_step</code>) with inputs held.</li>
<li>The String parameter <code>kernel</code> accepts "compiled" and "python"; both run
the compiled C kernels, which give the Python reference's numbers (bit for bit where
measured). Any other value is refused.</li>{extra}
</ul>
"""
#: what differs between the native FMI 2.0 and FMI 3.0 builds' pages
NATIVE_VERSIONS = {
    2: dict(fmi="2.0", p="fmi2", state="fmi2GetFMUstate, fmi2SetFMUstate",
            source_files=" or the SourceFiles of the model description", extra=""),
    3: dict(fmi="3.0", p="fmi3", state="fmi3GetFMUState, fmi3SetFMUState",
            source_files="",
            extra="\n<li>No event mode, clocks or early return: instantiate it with "
                  "<code>eventModeUsed</code> false. Its variables are Float64, Int32, "
                  "Boolean and String, with the value references of the FMI 2.0 build."
                  "</li>")}


def index_html(model_name, description, variables, declared, core_package,
               native=False, fmi_version=2):
    """The HTML page: what the FMU is, its ports and parameters, how a host runs it
    (``native``: the native build's host requirements instead of pythonfmu's, for
    its FMI ``fmi_version``, 2 or 3)."""
    if native:
        host = NATIVE_HOST_REQUIREMENTS.format(**NATIVE_VERSIONS[fmi_version])
    else:   # the kernel and RK4 paragraphs only where the FMU has those parameters
        host = HOST_REQUIREMENTS.format(
            core=escape(core_package),
            rk4=RK4 if "internal_step" in declared else NO_RK4) + \
            (KERNEL_SECTION if "kernel" in declared else "")
    rows = []
    for v in variables:
        info = declared[v.name]
        start = repr(v.getter()) if v.causality.name in ("parameter", "input") else ""
        deps = ", ".join(info["depends_on"]) if v.causality.name == "output" else ""
        if v.causality.name == "output" and not deps:
            deps = "none (a state)"
        rows.append("<tr>" + "".join(f"<td>{escape(str(c))}</td>" for c in (
            v.name, v.causality.name, type(v).__name__, info["unit"] or "", start, deps,
            v.description or "")) + "</tr>")
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{escape(model_name)}</title>
<style>body{{font-family:sans-serif;max-width:70em}}td,th{{border:1px solid #ccc;padding:2px 6px}}
table{{border-collapse:collapse}}</style></head><body>
<h1>{escape(model_name)}</h1>
<p>{escape(description)}</p>
<p>Part of astftsmc-fmi, the reference open implementation of the observer-based
ASTFTSMC quadrotor attitude controller. Port names, units and meaning follow the
project's port contract, <code>docs/ports.md</code> in the project's repository (the
table of this FMU's ports below is the same contract for this FMU); any FMU keeping it
can replace this one. The equations as implemented, with the choices the paper leaves
open, are in <code>docs/mathematics.md</code> of the same repository; its README shows
how to run the FMUs together.</p>
<h2>Variables</h2>
<p>"Same-instant dependencies" lists the inputs an output reacts to without a step
(direct feedthrough), as declared in ModelStructure/Outputs.</p>
<table><tr><th>name</th><th>causality</th><th>type</th><th>unit</th><th>start</th>
<th>same-instant dependencies</th><th>description</th></tr>
{chr(10).join(rows)}
</table>
{host}
</body></html>
"""
