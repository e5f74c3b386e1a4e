# Feature extraction: python -m cg.features extract arch=vit images=DIR [extract.KEY=VALUE ...]
batch_size: 64
workers: 4  # threads that read, hash, decode and preprocess images
device: auto  # auto (cuda when available, else cpu), cpu, cuda, cuda:N
precision: auto  # auto (fp16 autocast on GPU, fp32 on CPU), fp32, fp16, bf16
image_size: null  # override the model's input size in pixels: random-init tests and demos only
max_pixels: null  # images above this many pixels are downscaled while decoding; null = Pillow's limit (~89 MP)
mapping: null  # CSV with header path,object[,split] for image folders not laid out as <object>/<image>.<ext>
objects: data  # known objects: data (cg.data.objects(), the 269 CLIPGraphs objects), folders (every top-level folder), or a list
rooms: data  # rooms: data (cg.data.rooms(), the 17 CLIPGraphs rooms) or a list
store: null  # output store; null = ${paths.features_dir}/<model>__<weights id>.safetensors
cache_dir: ${paths.features_dir}/cache  # per-image features by content hash (resumable runs), a subfolder per encoder
# Prompt templates; "{}" is the name with underscores as spaces ("childs_room" reads "child's room").
# Each name's prompt embeddings are L2-normalised, averaged, and normalised again.
room_templates:
  - "a photo of a {}."
  - "a {} in a house."
  - "a photo of a {} in a house."
  - "an image of a {}."
  - "the {} of a home."
object_templates:
  - "a photo of a {}."
  - "a {} in a house."
  - "a photo of the {}."
  - "an image of a {}."
