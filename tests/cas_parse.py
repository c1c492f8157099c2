"""The closed forms of `lda derive --symbolic` parse in a standard CAS (SymPy) and evaluate,
there, to the numeric matrices at the same point.

Run by .ci/run after the cargo tests: python3 tests/cas_parse.py target/release/lda
"""
import json
import subprocess
import sys

from sympy import Symbol
from sympy.parsing.sympy_parser import convert_xor, parse_expr, standard_transformations

TRANSFORMS = standard_transformations + (convert_xor,)


def main(binary):
    out = subprocess.run(
        [binary, "derive", "models/servo.json", "--symbolic", "--format", "json", "--set", "q3=0.4"],
        check=True, capture_output=True, text=True,
    ).stdout
    report = json.loads(out)
    subs = {Symbol(k): v for k, v in report["point"].items()}
    checked = 0
    for o in report["observers"]:
        for sym, num in [("Phi_sym", "Phi"), ("Fstar_sym", "Fstar"), ("Mstar_sym", "Mstar"), ("Gstar_sym", "Gstar")]:
            for i, row in enumerate(o[sym]):
                for j, text in enumerate(row):
                    value = float(parse_expr(text, transformations=TRANSFORMS).subs(subs))
                    want = o[num][i][j]
                    assert abs(value - want) <= 1e-10 * max(abs(want), 1.0), (sym, i, j, text, value, want)
                    checked += 1
        for text in o["Bstar_sym"] + o["Bstar_x_sym"] + o["N_sym"]:
            parse_expr(text, transformations=TRANSFORMS)
            checked += 1
    print(f"{checked} passed, 0 failed")


if __name__ == "__main__":
    main(sys.argv[1])
