"""Build every FMU of the project into build/fmus/ (and their native twins into
build/fmus-native/, and those as FMI 3.0 FMUs into build/fmus-fmi3/), and an SSP of
each paper scenario into build/ssp/ (and with the native FMUs into build/ssp-native/)
(see ``python build_fmus.py -h``)."""

import sys
from pathlib import Path

from fmus.build import build_from_args, make_parser

HERE = Path(__file__).resolve().parent


def export_paper_ssps(fmu_dir, ssp_dir):
    """scenarios/*.toml as SSP archives, each validated against the SSP 1.0 schema."""
    from orchestrator import scenario, ssp
    from orchestrator.scenario import ScenarioError
    for toml in sorted((HERE / "scenarios").glob("*.toml")):
        try:
            path = ssp.export(scenario.load(toml, fmu_dir), Path(ssp_dir) / f"{toml.stem}.ssp")
        except ScenarioError as e:
            print(f"error: {e}", file=sys.stderr)
            return 1
        print(f"wrote and validated {path}")
    return 0


if __name__ == "__main__":
    parser = make_parser()
    parser.add_argument("--ssp-dir", type=Path, default=HERE / "build" / "ssp",
                        help="folder for the paper scenarios as SSP archives (default: "
                             "build/ssp; written when every FMU is built)")
    args = parser.parse_args()
    status = build_from_args(args)
    if status == 0 and not args.models:
        status = export_paper_ssps(args.output_dir, args.ssp_dir)
    if status == 0 and not args.models and args.native_built:
        status = export_paper_ssps(args.native_dir, Path(args.ssp_dir).parent / "ssp-native")
    sys.exit(status)
