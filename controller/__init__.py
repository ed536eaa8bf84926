"""The paper's controller, knowing nothing of FMI: design functions and stateful controllers."""
