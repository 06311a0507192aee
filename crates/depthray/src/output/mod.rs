//! Output writers: npy, 16-bit PNG, OpenEXR, colourised preview PNG, cameras.json.
