"""A two-joint BVH take (3 frames, Y up) that the reader accepts as written: the seed of the fuzz
and strict-number tests."""

BVH = """\
HIERARCHY
ROOT Hips
{
  OFFSET 0.0 0.0 0.0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0.0 10.0 0.0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0.0 5.0 0.0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
0.0 90.0 0.0 0.0 0.0 0.0 10.0 0.0 0.0
1.0 90.5 0.0 1.0 2.0 3.0 11.0 0.0 0.0
2.0 91.0 0.0 2.0 4.0 6.0 12.0 0.0 0.0
"""
