"""Camera tracking of objects on the array: HSV colour segmentation (OpenCV, the
``tracker`` extra), pixel → array-frame calibration, velocity, and the publisher of
``dms/object/<name>/pose`` (``sim track``); :mod:`sim.tracking.render` draws camera
frames of a MuJoCo world by ray casting, to test the tracker without a camera."""
