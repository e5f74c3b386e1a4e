"""paper.yaml, the only hand-typed numbers of the reports, cell by cell against the tables of the paper's LaTeX."""
import re
from importlib import resources

import pytest
import yaml

TABLES = {"table:lang_baseline": "table1", "table:CLIP-untrained": "table2", "table:our-model": "table3",
          "table:lang-claim": "table4", "table:final-comparison": "table5"}
ROWS = {"ConvNeXt": "convnext", "ViT": "vit", "RN50": "rn50", "RoBerta": "roberta", "GloVE": "glove",
        "Our[GCN-CLIP]": "clipgraphs", "GPT-3": "gpt3", "Best Lang Encoder": "best_language_encoder"}
COLUMNS = ("mAP", "hit1", "hit3", "hit5")  # Test mAP, Top-1, Top-3, Top-5


def latex_tables(text: str) -> dict[str, dict[str, dict[str, str]]]:
    """``{label: {row label: {metric: cell text}}}`` of every ``table`` environment with a label."""
    found = {}
    for body in re.findall(r"\\begin\{table\}(.*?)\\end\{table\}", text, flags=re.S):
        label = re.search(r"\\label\{([^}]*)\}", body)
        rows = re.search(r"\\midrule(.*?)\\bottomrule", body, flags=re.S)
        if not (label and rows):
            continue
        table = {}
        for line in rows.group(1).split("\\\\"):
            cells = [c.strip() for c in line.strip().split("&")]
            if len(cells) < 5:
                continue
            name = re.sub(r"\s*\[\\ref\{[^}]*\}\]", "", cells[0])
            values = [re.sub(r"\\textbf\{([^}]*)\}|\{([^}]*)\}", lambda m: m.group(1) or m.group(2), c) for c in cells[1:5]]
            table[name] = dict(zip(COLUMNS, values))
        found[label.group(1)] = table
    return found


@pytest.fixture(scope="module")
def tex_tables(data_mirror):
    """The paper's tables; the paper lies beside the data mirror (``../shared/paper`` beside ``../shared/data``)."""
    tex = data_mirror.parent / "paper" / "clipgraphs-paper.tex"
    if not tex.is_file():
        pytest.skip(f"no paper at {tex}")
    return latex_tables(tex.read_text())


@pytest.fixture(scope="module")
def paper_yaml():
    return yaml.safe_load(resources.files("cg.report").joinpath("paper.yaml").read_text())


def test_the_parser_reads_every_table(tex_tables):
    assert set(TABLES) <= set(tex_tables)
    assert tex_tables["table:final-comparison"]["GPT-3"] == {"mAP": "0.66", "hit1": "0.52", "hit3": "0.76", "hit5": "0.81"}


@pytest.mark.parametrize("label", sorted(TABLES))
def test_paper_yaml_equals_the_latex_table(tex_tables, paper_yaml, label):
    ours = paper_yaml[TABLES[label]]
    theirs = {ROWS[name]: row for name, row in tex_tables[label].items()}
    assert set(ours) == set(theirs)
    for row, cells in theirs.items():
        for metric, text in cells.items():
            assert ours[row][metric] == float(text), f"{TABLES[label]}.{row}.{metric}: paper {text}"
    assert set(paper_yaml) == set(TABLES.values())
