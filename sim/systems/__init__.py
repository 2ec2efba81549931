"""JSBSim ``<system>`` files of the project (package data): the inner loop the plant appends."""
