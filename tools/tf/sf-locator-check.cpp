/* sf-locator-check: checks locator (marker body) definitions against the design document's
 * Table 8.1 (marker count, diameter, centre distances, segment distances, collinear/coplanar).
 *
 *   sf-locator-check FILE.json
 *
 * FILE is a tree configuration with a "locators" list, or one locator
 * {"name": ..., "marker_diameter_mm": 10, "markers": [[x,y,z], ...]}.
 * Prints every finding; exits 1 when a minimum requirement is violated, 0 otherwise. */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <cstdio>
#include <string>

#include "sf-tree-config.h"

int main(int argc, char **argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: sf-locator-check FILE.json\n");
    return 2;
  }
  gchar *text = NULL;
  gsize len = 0;
  if (!g_file_get_contents(argv[1], &text, &len, NULL)) {
    std::fprintf(stderr, "sf-locator-check: cannot read %s\n", argv[1]);
    return 2;
  }
  std::string json(text, len);
  g_free(text);
  if (json.find("\"locators\"") == std::string::npos)
    json = "{\"locators\": [" + json + "]}";
  sf::TreeConfig cfg;
  cfg.path = argv[1];
  std::string err;
  if (!sf::parseTreeConfig(json, "", &cfg, &err)) {
    std::fprintf(stderr, "sf-locator-check: %s\n", err.c_str());
    return 2;
  }
  int errors = 0, warnings = 0;
  for (const auto &l : cfg.locators) {
    const auto issues = sf::tf::checkLocatorGeometry(l);
    for (const auto &i : issues) {
      std::printf("%s: %s\n", i.error ? "error" : "warning", i.message.c_str());
      (i.error ? errors : warnings)++;
    }
    if (issues.empty())
      std::printf("ok: locator \"%s\" (%zu markers) meets every requirement of Table 8.1\n",
                  l.name.c_str(), l.markers.size());
  }
  std::printf("%zu locators, %d errors, %d warnings\n", cfg.locators.size(), errors, warnings);
  return errors ? 1 : 0;
}
