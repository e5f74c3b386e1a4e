"""cg: a CLIPGraphs reproduction and ablation harness."""
import warnings

# torch_geometric scripts a few helpers with torch.jit at import, which torch 2.14 deprecates: a warning
# on every command that nobody using cg can act on
warnings.filterwarnings("ignore", message=r"`torch\.jit\.script` is deprecated", category=FutureWarning)
