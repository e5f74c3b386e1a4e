"""cg: a CLIPGraphs reproduction and ablation harness."""
import os
import warnings

# torch_geometric scripts a few helpers with torch.jit at import, which torch 2.14 deprecates: a warning
# on every command that nobody using cg can act on
warnings.filterwarnings("ignore", message=r"`torch\.jit\.script` is deprecated", category=FutureWarning)

# MLflow's usage telemetry (on by default outside CI) runs a thread that sets and unsets an environment
# variable while requests to a tracking server read the environment: a log-batch call of a parallel
# multirun died of it. Offline it has nothing to send anyway. Read when mlflow is first imported, which
# every cg module does after this package; jobs and workers started from here inherit it.
os.environ["MLFLOW_DISABLE_TELEMETRY"] = "true"
