"""The figures' math-text labels: `pmp_shoot.plots.figures.tex` on the names problems use."""

from __future__ import annotations

import pytest

from pmp_shoot.plots.figures import pyplot, tex


@pytest.mark.parametrize("name, expected", [
    ("theta", "$\\theta$"), ("u3", "$u_{3}$"), ("lambda4", "$\\lambda_{4}$"), ("t_f", "$t_{f}$"),
    ("phi_u3", "$\\varphi_{u_{3}}$"), ("eps", "$\\varepsilon$"), ("Omega", "$\\Omega$"),
    ("u3_sing", "$u_{3,\\mathrm{sing}}$"), ("u_max", "$u_{\\mathrm{max}}$"), ("m1_b", "$m_{1,b}$"),
    ("x10", "$x_{10}$"), ("lambda_theta", "$\\lambda_{\\theta}$"),
    ("k__2", "k__2"), ("a_b_c", "a_b_c"), ("_x", "_x"), ("Δ", "Δ"), ("two words", "two words"),
])
def test_tex_of_symbol_names(name, expected):
    assert tex(name) == expected


def test_every_label_renders():
    """A user's parameter name must never make a figure fail: each label goes through mathtext."""
    plt = pyplot()
    fig, ax = plt.subplots()
    for name in ("theta", "u3_sing", "phi_u3", "k__2", "u_max", "m1_b", "a_b_c", "x_{1}", "$", "50%"):
        ax.set_title(tex(name))
        fig.canvas.draw()
    plt.close(fig)


def test_a_problem_description_with_dollar_signs_plots(tmp_path, capsys):
    """A model file whose description has dollar signs: the extremal and the transcription
    figures are written, the description shown as it is (mathtext failed on '$ ^^ $')."""
    from pmp_shoot.cli import main

    model = tmp_path / "priced.py"
    model.write_text(
        "import sympy as sp\n"
        "from pmp_shoot import Control, Problem, free\n"
        "x1, x2, u = sp.symbols('x1 x2 u', real=True)\n"
        "PROBLEM = Problem(name='priced', description='minimum time, priced in $ ^^ $ units',\n"
        "                  states=(x1, x2), controls=(Control(u, -1, 1),), dynamics=(x2, u), lagrange=1,\n"
        "                  final_time=free(guess=2.0), initial=(-1, 0), final=(0, 0))\n")
    for argv in (["solve", "--model", str(model), "--from-transcription", "--grid", "50", "--plot",
                  str(tmp_path / "e.png"), "--quiet"],
                 ["transcribe", "--model", str(model), "--grid", "40", "--starts", "1", "--plot",
                  str(tmp_path / "t.png"), "--quiet"]):
        assert main(argv) == 0, capsys.readouterr().err
    capsys.readouterr()
    assert (tmp_path / "e.png").stat().st_size > 10000 and (tmp_path / "t.png").stat().st_size > 10000
