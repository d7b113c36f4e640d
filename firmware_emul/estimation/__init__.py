"""State estimation from the sensor samples (FRD body, NED earth): attitude (gyro integration
with accelerometer and magnetometer drift correction), altitude (baro + vertical
acceleration), horizontal position (GPS + horizontal acceleration)."""
