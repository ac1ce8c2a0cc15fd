#pragma once
// The SQLite schema of a3d-server as forward migrations: entry i takes the database from
// schema version i to i+1 (PRAGMA user_version). Never edit a released entry; append one.

#include <string>
#include <vector>

namespace a3d::server {

const std::vector<std::string>& SchemaMigrations();

}  // namespace a3d::server
