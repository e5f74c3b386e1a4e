"""The unseen page's rows (``cg.report.unseen_cells``): the command each row tells a user to run."""
from cg.report.unseen_cells import RECOMMENDED, SYSTEMS, ZERO_SHOT, System


def test_each_rows_command_names_what_sets_it_apart():
    housekeep_top = next(s for s in SYSTEMS if s.label.endswith("Housekeep labels (one room)"))
    assert housekeep_top.command("vit") == "python -m cg.run method=prototypes labels=housekeep_top selection=cv arch=vit"
    released = System("released labels", {"method": "prototypes", "labels": "released"}, "cv")
    assert released.command("rn50") == "python -m cg.run method=prototypes selection=cv arch=rn50"  # the default
    assert RECOMMENDED.command("convnext", nested=True) == \
        "python -m cg.run +experiment=ours_unseen arch=convnext protocol.split.folds=5 protocol.split.fold=F"
    assert SYSTEMS[1].command("vit") == "python -m cg.run model=gcn arch=vit" and ZERO_SHOT.command("vit") == \
        "python -m cg.run method=zero_shot arch=vit"
