"""What a robot's lidar tells it: people in a laser scan (`PeopleDetector`), tracked over
time (`PeopleTracker`), and scans read from bags (`elevnav.perception.bags`)."""
