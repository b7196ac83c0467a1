"""``recognize FILE.yaml [--models FILE] [--json]``: recognition of a query file, offline.

    ros2 run april_recognition recognize features.yaml            # a table a person reads
    ros2 run april_recognition recognize features.yaml --json     # one JSON object

The file holds sensed features (world frame) and, optionally, the fixed vision's
footprint (april_recognition.files). ``--support-height Z`` says that the object rests
on its base on a horizontal surface at world height Z (m), as objects on the cell's table
do: it is what tells a model from the same model turned over (an L block from its mirror
image) and one height from another on the same footprint. With ``--json`` the output is
one object: ``hypotheses`` (best first; each with ``model``, ``location``: the model
frame in world as ``[x, y, z, psi, theta, phi]``, ``covariance``: 36 numbers, SPmodel,
in the model frame, ``pairings``: ``[feature index, model feature name or null]`` pairs,
``score``, ``probability``), ``nodes_expanded`` and ``seconds``. Exit status 0 when it
ran, whatever it found; 1 with one error line for bad input.
"""

import argparse
import json
import os
import sys

import numpy as np

from april_description.config_file import ConfigError
from april_description.models import load_models
from april_recognition.files import load_query
from april_recognition.models import compile_library
from april_recognition.recognizer import PARAMETERS, Recognizer
from april_recognition.sensed import InputError, Support


def _table(result, features) -> str:
    lines = [f"{len(result.hypotheses)} hypotheses from {len(features)} features "
             f"({result.nodes_expanded} tree nodes, {result.seconds:.3f} s)"]
    for rank, h in enumerate(result.hypotheses, start=1):
        std = np.sqrt(np.clip(np.diag(h.cov), 0.0, None))
        x = h.x
        lines.append(f"{rank:2d}. {h.model}: probability {h.probability:.3f}, "
                     f"score {h.score:.1f}"
                     + (", the prior taken for a gross error" if h.footprint_left_out
                        else ""))
        lines.append(f"    at x {x[0]:.4f} y {x[1]:.4f} z {x[2]:.4f} m, "
                     f"yaw {np.degrees(x[5]):.2f} pitch {np.degrees(x[4]):.2f} "
                     f"roll {np.degrees(x[3]):.2f} deg")
        lines.append(f"    std {1e3 * std[0]:.2f} {1e3 * std[1]:.2f} {1e3 * std[2]:.2f} mm, "
                     f"{1e3 * std[3]:.2f} {1e3 * std[4]:.2f} {1e3 * std[5]:.2f} mrad")
        pairs = ", ".join(f"{i}: {name or 'spurious'}" for i, name in enumerate(h.pairings))
        lines.append(f"    features {pairs}")
    if not result.hypotheses:
        lines.append("no model of the library fits the features")
    return "\n".join(lines)


def as_json(result) -> dict:
    """The ``--json`` object of a Result."""
    return {
        "hypotheses": [{
            "model": h.model, "location": [float(v) for v in h.x],
            "covariance": [float(v) for v in np.ravel(h.cov)],
            "pairings": [[i, name] for i, name in enumerate(h.pairings)],
            "score": float(h.score), "probability": float(h.probability),
            "footprint_left_out": bool(h.footprint_left_out),
        } for h in result.hypotheses],
        "nodes_expanded": int(result.nodes_expanded),
        "seconds": float(result.seconds),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="recognize", description="Recognize and locate an object from sensed features "
        "by the geometric constraints between them.")
    parser.add_argument("file", help="query file: features and optional prior (YAML)")
    parser.add_argument("--models", help="model library (default: april_description's)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--gate", type=float, default=0.99,
                        help="confidence of the chi-square gates (default 0.99)")
    parser.add_argument("--max-nulls", type=int, default=2,
                        help="sensed features that may be spurious (default 2)")
    parser.add_argument("--footprint-outlier", type=float,
                        default=PARAMETERS["footprint_outlier"].default,
                        help="probability that the prior footprint is a gross error (its "
                             "null branch; default 0.01; 0: always trusted)")
    parser.add_argument("--support-height", type=float,
                        help="the object rests on its base at this world height (m)")
    parser.add_argument("--crossing-jump", type=float, default=0.0,
                        help="edges where a crossing watching for this jump finds them (m; "
                             "the sensing server's jump_threshold for the edges it sensed; "
                             "default 0: where the models have them)")
    args, _ros = parser.parse_known_args(argv)
    try:
        features, prior = load_query(args.file)
        library = load_models(args.models)
        if not 0.0 <= args.crossing_jump < 0.1:
            raise InputError(f"--crossing-jump must be in [0, 0.1) m, got "
                             f"{args.crossing_jump}")
        recognizer = Recognizer(compile_library(library, args.crossing_jump), gate=args.gate,
                                max_nulls=args.max_nulls,
                                footprint_outlier=args.footprint_outlier)
        support = None
        if args.support_height is not None:
            if not np.isfinite(args.support_height):
                raise InputError(f"--support-height must be finite, got {args.support_height}")
            support = Support(args.support_height)
        result = recognizer.recognize(features, prior, support)
    except (ConfigError, InputError, ValueError) as error:
        print(f"recognize: error: {error}", file=sys.stderr)
        return 1
    try:
        print(json.dumps(as_json(result)) if args.json else _table(result, features),
              flush=True)
    except BrokenPipeError:            # a reader that stopped early (| head): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


if __name__ == "__main__":
    sys.exit(main())
