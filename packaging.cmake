# Install rules and the Debian package (cpack -G DEB). Included from the top CMakeLists.
#   cmake --install build --prefix /usr      binaries, units, default config, RAPID module, docs
#   (cd build && cpack -G DEB)               handeye_<version>_<arch>.deb
# The binaries' own install(TARGETS) is in daemon/CMakeLists.txt.
set(HANDEYE_SYSTEMD_UNIT_DIR "lib/systemd/system" CACHE STRING "where the systemd units go (relative to the prefix)")
set(HANDEYE_SYSUSERS_DIR "lib/sysusers.d" CACHE STRING "where the sysusers.d snippet goes (relative to the prefix)")

install(FILES systemd/handeyed.service systemd/handeyed.socket DESTINATION ${HANDEYE_SYSTEMD_UNIT_DIR})
install(FILES systemd/handeyed.sysusers DESTINATION ${HANDEYE_SYSUSERS_DIR} RENAME handeyed.conf)
# /etc is absolute: a package's configuration lives there whatever the prefix.
install(FILES config/handeyed.json DESTINATION /etc/handeyed)
install(DIRECTORY scripts/rapid/ DESTINATION ${CMAKE_INSTALL_DATADIR}/handeyed/rapid)
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR} FILES_MATCHING PATTERN "*.md")

set(CPACK_PACKAGE_NAME "handeye")
set(CPACK_PACKAGE_VENDOR "handeye")
set(CPACK_PACKAGE_CONTACT "handeye maintainers <maintainers@handeye.invalid>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Hand-eye calibration of a Gocator line-laser sensor on an ABB robot")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGING_INSTALL_PREFIX "/usr")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION "science")
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "systemd")
# /etc/handeyed/handeyed.json is a conffile: an upgrade keeps the operator's edits.
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${PROJECT_SOURCE_DIR}/systemd/debian/conffiles
    ${PROJECT_SOURCE_DIR}/systemd/debian/postinst
    ${PROJECT_SOURCE_DIR}/systemd/debian/prerm
    ${PROJECT_SOURCE_DIR}/systemd/debian/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
