"""rllib_moeguide.tune.figure: the report's learning-curve figure, every row of a sweep told apart."""

import matplotlib

matplotlib.use("Agg")

import pandas as pd  # noqa: E402
from matplotlib.colors import to_hex  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from rllib_moeguide.tune import figure  # noqa: E402


def test_a_sweep_of_more_than_ten_rows_draws_each_row_and_its_band_in_its_own_style(tmp_path, monkeypatch):
    """matplotlib has 10 cycle colours: an 11th row (HalfCheetah's ablation sweep has 11) was drawn as the 1st."""
    rows = [(f"method {i:02d}", "") for i in range(12)]  # the figure sorts its rows by name
    episodes = pd.DataFrame(
        [
            {
                "env": "Swimmer-v5",
                "method": method,
                "setting": setting,
                "trial": f"t{i}",
                "env_steps": step,
                "return": i,
            }
            for i, (method, setting) in enumerate(rows)
            for step in range(100, 1001, 100)
        ]
    )
    drawn = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, *args, **kwargs: drawn.append(fig))
    figure.plot_learning_curves(pd.DataFrame(), episodes, str(tmp_path / "curves.png"), curve_episodes=10)
    (ax,) = drawn[0].axes
    styles = [(to_hex(line.get_color()), line.get_linestyle()) for line in ax.get_lines()]
    assert len(styles) == 12 and len(set(styles)) == 12, styles
    bands = [to_hex(band.get_facecolor()) for band in ax.collections]
    assert bands == [color for color, _ in styles]  # each row's ± std band in its line's colour
    assert [text.get_text() for text in ax.get_legend().get_texts()] == [f"method {i:02d} (n=1)" for i in range(12)]


def test_a_row_keeps_its_style_in_every_env_panel(tmp_path, monkeypatch):
    """The first env lacks row 'a': row 'b' is still drawn in the same style in both panels."""
    runs = [("A-v0", "b"), ("B-v0", "a"), ("B-v0", "b")]
    episodes = pd.DataFrame(
        [
            {"env": env, "method": method, "setting": "", "trial": f"{env} {method}", "env_steps": step, "return": 1.0}
            for env, method in runs
            for step in range(100, 1001, 100)
        ]
    )
    drawn = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, *args, **kwargs: drawn.append(fig))
    figure.plot_learning_curves(pd.DataFrame(), episodes, str(tmp_path / "curves.png"), curve_episodes=10)
    first, second = drawn[0].axes
    style = lambda line: (to_hex(line.get_color()), line.get_linestyle())  # noqa: E731
    (b_in_first,) = first.get_lines()
    a_in_second, b_in_second = second.get_lines()
    assert style(b_in_first) == style(b_in_second) != style(a_in_second)
