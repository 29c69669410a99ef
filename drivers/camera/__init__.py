"""Camera backends: OpenCV (V4L2/UVC, GStreamer, video files) and GenICam (harvesters)."""
