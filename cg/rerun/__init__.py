"""``python -m cg.rerun``: rerun finished runs and say which numbers came out the same. The command line is in
``cg.rerun.__main__``, the work in ``cg.rerun.reruns``; the package imports nothing itself, so that ``--help``
answers without torch and MLflow."""
