"""The camera in the loop: its model (pixels <-> base-frame directions) and the pixel tracker."""
