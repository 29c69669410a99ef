"""Putting the firmware on the rover: offline bundle, install and rollback, the doctor.

``bundle`` builds the one tarball a rover needs (wheelhouse for its architecture, ONNX
models, prompt cache, config, install script); ``install`` turns an unpacked bundle into
a release under a prefix with its systemd units, udev rules and CAN bring-up;
``doctor`` says whether the rover can drive and what to fix; ``rotation`` keeps the
mission recordings within their disk budget. docs/deploying.md is the walk-through.
"""
