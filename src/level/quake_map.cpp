// Quake .map reading: tokens, entities and brushes, brush polygons, the CSG of faces, and the
// Level (quake_map.h).
#include "level/quake_map.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>

#include "common/error.h"
#include "common/numeric.h"
#include "common/polygon3.h"
#include "level/wad.h"

namespace baker {

const std::string* MapEntity::find(const std::string& key) const {
  for (auto it = keys.rbegin(); it != keys.rend(); ++it)
    if (it->first == key) return &it->second;
  return nullptr;
}

std::string MapEntity::get(const std::string& key, const std::string& otherwise) const {
  const std::string* v = find(key);
  return v ? *v : otherwise;
}

namespace {

// --- tokens -------------------------------------------------------------------------------------

struct Token {
  enum Kind { End, Open, Close, LParen, RParen, LBracket, RBracket, String, Word } kind = End;
  std::string text;
  int line = 0;
};

class Lexer {
 public:
  Lexer(const std::string& text, const std::string& path) : s_(text), path_(path) {}

  [[noreturn]] void fail(int line, const std::string& what) const {
    throw InputError(path_, fmt::format("line {}: {}", line, what));
  }

  Token next() {
    skip();
    Token t;
    t.line = line_;
    if (at_ >= s_.size()) return t;
    const char c = s_[at_];
    const char* singles = "{}()[]";
    if (const char* p = std::strchr(singles, c); p && c != '\0') {
      ++at_;
      t.kind = Token::Kind(Token::Open + (p - singles));
      t.text = std::string(1, c);
      return t;
    }
    if (c == '"') {
      const size_t end = s_.find('"', at_ + 1);
      if (end == std::string::npos) fail(line_, "a quoted string is not closed");
      t.kind = Token::String;
      t.text = s_.substr(at_ + 1, end - at_ - 1);
      if (t.text.find('\n') != std::string::npos) fail(line_, "a quoted string runs past its line");
      at_ = end + 1;
      return t;
    }
    t.kind = Token::Word;
    t.text = word();
    return t;
  }

  // A bare word up to white space, whatever it holds: texture names may contain { ( [ * + .
  std::string word() {
    skip();
    const size_t start = at_;
    while (at_ < s_.size() && !std::isspace(static_cast<unsigned char>(s_[at_]))) ++at_;
    return s_.substr(start, at_ - start);
  }

  int line() {
    skip();
    return line_;
  }

 private:
  void skip() {
    while (at_ < s_.size()) {
      const char c = s_[at_];
      if (c == '\n') {
        ++line_;
        ++at_;
      } else if (std::isspace(static_cast<unsigned char>(c))) {
        ++at_;
      } else if (c == '/' && at_ + 1 < s_.size() && s_[at_ + 1] == '/') {
        while (at_ < s_.size() && s_[at_] != '\n') ++at_;
      } else {
        break;
      }
    }
  }

  const std::string& s_;
  const std::string& path_;
  size_t at_ = 0;
  int line_ = 1;
};

class Parser {
 public:
  Parser(const std::string& text, const std::string& path) : lex_(text, path) {}

  std::vector<MapEntity> run() {
    std::vector<MapEntity> out;
    for (Token t = lex_.next(); t.kind != Token::End; t = lex_.next()) {
      if (t.kind != Token::Open)
        lex_.fail(t.line, fmt::format("expected '{{' to start an entity, found '{}'", t.text));
      out.push_back(entity(t.line));
    }
    if (out.empty()) lex_.fail(1, "holds no entity (not a .map file?)");
    return out;
  }

 private:
  MapEntity entity(int line) {
    MapEntity e;
    e.line = line;
    for (;;) {
      Token t = lex_.next();
      if (t.kind == Token::Close) return e;
      if (t.kind == Token::End) lex_.fail(line, "this entity's '{' is never closed");
      if (t.kind == Token::String) {
        Token v = lex_.next();
        if (v.kind != Token::String)
          lex_.fail(v.line, fmt::format("the key \"{}\" has no quoted value", t.text));
        e.keys.push_back({t.text, v.text});
      } else if (t.kind == Token::Open) {
        e.brushes.push_back(brush(t.line));
      } else {
        lex_.fail(t.line, fmt::format("expected a \"key\", a brush or '}}', found '{}'", t.text));
      }
    }
  }

  MapBrush brush(int line) {
    MapBrush b;
    b.line = line;
    for (;;) {
      Token t = lex_.next();
      if (t.kind == Token::Close) return b;
      if (t.kind == Token::End) lex_.fail(line, "this brush's '{' is never closed");
      if (t.kind == Token::Word && (t.text == "brushDef" || t.text == "patchDef2"))
        lex_.fail(
            t.line,
            t.text + " (Quake 3 / Doom 3 format) is not read; save as Quake standard or Valve 220");
      if (t.kind != Token::LParen)
        lex_.fail(t.line, fmt::format("expected '(' to start a face, found '{}'", t.text));
      b.faces.push_back(face(t.line));
    }
  }

  double number(int line, const char* what) {
    const std::string w = lex_.word();
    double v = 0.0;
    const auto r = std::from_chars(w.data(), w.data() + w.size(), v);
    if (w.empty() || r.ec != std::errc() || r.ptr != w.data() + w.size() || !std::isfinite(v))
      lex_.fail(line, fmt::format("{} is not a number: '{}'", what, w));
    return v;
  }

  void expect(Token::Kind k, const char* text, int line) {
    Token t = lex_.next();
    if (t.kind != k) lex_.fail(line, fmt::format("expected '{}', found '{}'", text, t.text));
  }

  MapFace face(int line) {
    MapFace f;
    f.line = line;
    for (int p = 0; p < 3; ++p) {
      if (p > 0) expect(Token::LParen, "(", line);
      for (int c = 0; c < 3; ++c) f.points[p][c] = number(line, "a plane point's coordinate");
      expect(Token::RParen, ")", line);
    }
    f.texture = lex_.word();
    if (f.texture.empty()) lex_.fail(line, "a face has no texture name");
    // Valve 220: [ ux uy uz uoffset ] [ vx vy vz voffset ] rotation scaleX scaleY.
    const int here = lex_.line();
    Token peek = peekBracket();
    if (peek.kind == Token::LBracket) {
      f.valve = true;
      for (glm::dvec4* axis : {&f.axisU, &f.axisV}) {
        if (axis == &f.axisV) expect(Token::LBracket, "[", line);
        for (int c = 0; c < 4; ++c) (*axis)[c] = number(line, "a Valve 220 texture axis");
        expect(Token::RBracket, "]", line);
      }
      f.rotation = number(line, "the texture rotation");
    } else {
      f.offset[0] = number(line, "the texture x offset");
      f.offset[1] = number(line, "the texture y offset");
      f.rotation = number(line, "the texture rotation");
    }
    f.scale[0] = number(line, "the texture x scale");
    f.scale[1] = number(line, "the texture y scale");
    (void)here;
    // Quake 2 style extras (contents, flags, value) on the same line are read past.
    while (lex_.line() == line && peekNumber()) lex_.word();
    return f;
  }

  // Whether the next token is '[' (consumed when it is).
  Token peekBracket() {
    const std::string w = peekWord();
    if (w == "[") return lex_.next();
    return {};
  }
  bool peekNumber() {
    const std::string w = peekWord();
    double v;
    return !w.empty() && std::from_chars(w.data(), w.data() + w.size(), v).ec == std::errc();
  }
  std::string peekWord() {
    Lexer copy = lex_;
    return copy.word();
  }

  Lexer lex_;
};

// --- brushes to polygons --------------------------------------------------------------------

using Poly = Polygon3;

// Map compilers' tolerances, in map units: a vertex this close to a plane is on it, and a
// coordinate this close to an integer is that integer (brush planes come from integer points).
constexpr double kMapOnPlane = 1e-3;
constexpr double kMapSnap = 1e-4;
constexpr double kMapHuge = 1 << 20;  // the base winding's half side, beyond any map's extent

struct Plane {
  glm::dvec3 n{0.0};
  double d = 0.0;
  double dist(const glm::dvec3& x) const { return glm::dot(n, x) - d; }
};

void split(const Poly& in, const Plane& p, Poly* front, Poly* back) {
  splitPolygon(in, glm::dvec4(p.n, p.d), kMapOnPlane, front, back);
}

double area(const Poly& p) { return polygonArea(p); }

double snap(double x) {
  const double r = std::round(x);
  return std::abs(x - r) < kMapSnap ? r : x;
}

enum class Contents : uint8_t { Solid, Liquid, NonVisual };

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Faces that are never drawn: brushes made only of them are clipping or trigger volumes.
bool nonVisualTexture(const std::string& t) {
  return t == "clip" || t == "trigger" || t == "hint" || t == "hintskip" || t == "skip" ||
         t == "origin" || t == "null" || t == "common/clip";
}

struct BrushFace {
  Plane plane;
  std::string texture;  // lower case
  Poly winding;         // convex, counter-clockwise seen from the plane's front
};

struct Brush {
  std::vector<BrushFace> faces;
  Contents contents = Contents::Solid;
  glm::dvec3 lo{0.0}, hi{0.0};
  int line = 0;
};

Brush makeBrush(const MapBrush& mb, const std::string& path) {
  Brush b;
  b.line = mb.line;
  auto fail = [&](const std::string& why) {
    throw InputError(path, fmt::format("line {}: {}", mb.line, why));
  };
  for (const MapFace& f : mb.faces) {
    const glm::dvec3 n = glm::cross(f.points[0] - f.points[1], f.points[2] - f.points[1]);
    const double len = glm::length(n);
    if (!(len > 0.0)) fail(fmt::format("line {}: a face's three points are collinear", f.line));
    Plane p{n / len, glm::dot(n / len, f.points[1])};
    bool duplicate = false;
    for (const BrushFace& g : b.faces)
      duplicate = duplicate || (glm::dot(g.plane.n, p.n) > 1.0 - 1e-12 &&
                                std::abs(g.plane.d - p.d) < kMapOnPlane);
    if (!duplicate) b.faces.push_back({p, lower(f.texture), {}});
  }
  if (b.faces.size() < 4)
    fail(
        fmt::format("a brush with {} distinct planes (at least 4 bound a volume)", b.faces.size()));
  size_t nonEmpty = 0;
  b.lo = glm::dvec3(std::numeric_limits<double>::infinity());
  b.hi = -b.lo;
  for (size_t i = 0; i < b.faces.size(); ++i) {
    const Plane& p = b.faces[i].plane;
    const glm::dvec3 axis = std::abs(p.n.z) < 0.9 ? glm::dvec3(0, 0, 1) : glm::dvec3(1, 0, 0);
    const glm::dvec3 u = glm::normalize(glm::cross(axis, p.n)), v = glm::cross(p.n, u);
    const glm::dvec3 c = p.d * p.n;
    Poly front, back;
    Poly w{c - kMapHuge * u - kMapHuge * v, c + kMapHuge * u - kMapHuge * v,
           c + kMapHuge * u + kMapHuge * v, c - kMapHuge * u + kMapHuge * v};
    for (size_t j = 0; j < b.faces.size() && w.size() >= 3; ++j)
      if (j != i) {
        split(w, b.faces[j].plane, &front, &back);
        w.swap(back);
      }
    for (glm::dvec3& x : w) x = {snap(x.x), snap(x.y), snap(x.z)};
    if (w.size() < 3 || area(w) < kMapOnPlane) {
      w.clear();
    } else {
      ++nonEmpty;
      for (const glm::dvec3& x : w) b.lo = glm::min(b.lo, x), b.hi = glm::max(b.hi, x);
    }
    b.faces[i].winding = std::move(w);
  }
  if (nonEmpty < 4) fail("a brush whose planes enclose no volume");
  bool allNonVisual = true, liquid = false;
  for (const BrushFace& f : b.faces) {
    allNonVisual = allNonVisual && nonVisualTexture(f.texture);
    liquid = liquid || (!f.texture.empty() && f.texture[0] == '*');
  }
  b.contents = allNonVisual ? Contents::NonVisual : (liquid ? Contents::Liquid : Contents::Solid);
  return b;
}

bool overlaps(const glm::dvec3& alo, const glm::dvec3& ahi, const glm::dvec3& blo,
              const glm::dvec3& bhi) {
  const double e = kMapOnPlane;
  return alo.x <= bhi.x + e && blo.x <= ahi.x + e && alo.y <= bhi.y + e && blo.y <= ahi.y + e &&
         alo.z <= bhi.z + e && blo.z <= ahi.z + e;
}

// qbsp's CSG of faces: the parts of brush `a`'s face `f` outside every other solid
// brush of the world or of a's own entity. On another brush's plane a fragment facing the other way
// lies against that brush (two touching solids: hidden); one facing the same way is a shared
// surface, kept once: by the later brush, so overlapping brushes leave exactly one face there.
std::vector<Poly> visibleParts(const std::vector<Brush>& brushes, const std::vector<size_t>& entity,
                               size_t a, const BrushFace& f) {
  std::vector<Poly> parts{f.winding}, next, kept;
  glm::dvec3 lo(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const glm::dvec3& x : f.winding) lo = glm::min(lo, x), hi = glm::max(hi, x);
  Poly front, back;
  for (size_t b = 0; b < brushes.size() && !parts.empty(); ++b) {
    const Brush& B = brushes[b];
    if (b == a || B.contents != Contents::Solid || !overlaps(lo, hi, B.lo, B.hi)) continue;
    if (entity[b] != 0 && entity[b] != entity[a]) continue;  // a brush entity cuts only itself
    next.clear();
    for (Poly& p : parts) {
      // Walk B's planes: what lies in front of one is outside B and visible as far as B goes.
      Poly inside = p;
      bool outside = false;
      for (const BrushFace& bf : B.faces) {
        bool on = true;
        for (const glm::dvec3& x : inside) on = on && std::abs(bf.plane.dist(x)) <= kMapOnPlane;
        if (on) {
          const bool sameWay = glm::dot(bf.plane.n, f.plane.n) > 0.0;
          if (sameWay && a > b) {  // the later brush keeps the shared face
            outside = true;
            break;
          }
          continue;  // against B, or B's copy wins: inside as far as this plane goes
        }
        split(inside, bf.plane, &front, &back);
        if (front.size() >= 3 && area(front) > kMapOnPlane) next.push_back(front);
        inside.swap(back);
        if (inside.size() < 3 || area(inside) <= kMapOnPlane) {
          outside = true;  // nothing left inside B
          inside.clear();
          break;
        }
      }
      if (outside && !inside.empty()) next.push_back(inside);
    }
    parts.swap(next);
  }
  return parts;
}

// --- entities to the Level --------------------------------------------------------------------

// Quake (x, y, z), z up, to the Level's y up: (x, z, -y), a rotation (determinant 1).
glm::dvec3 toLevel(const glm::dvec3& q) { return {q.x, q.z, -q.y}; }

glm::dvec3 parseVec3(const std::string& s, const std::string& path, int line, const char* key) {
  glm::dvec3 v(0.0);
  const char* p = s.data();
  const char* end = s.data() + s.size();
  for (int c = 0; c < 3; ++c) {
    while (p < end && std::isspace(static_cast<unsigned char>(*p))) ++p;
    const auto r = std::from_chars(p, end, v[c]);
    if (r.ec != std::errc() || !std::isfinite(v[c]))
      throw InputError(path,
                       fmt::format("line {}: \"{}\" \"{}\" is not three numbers", line, key, s));
    p = r.ptr;
  }
  return v;
}

double parseNumber(const std::string& s, const std::string& path, int line, const char* key) {
  double v = 0.0;
  const char* b = s.data();
  while (b < s.data() + s.size() && std::isspace(static_cast<unsigned char>(*b))) ++b;
  const auto r = std::from_chars(b, s.data() + s.size(), v);
  if (r.ec != std::errc() || !std::isfinite(v))
    throw InputError(path, fmt::format("line {}: \"{}\" \"{}\" is not a number", line, key, s));
  return v;
}

struct Textures {
  std::map<std::string, glm::dvec3> colour;  // lower-case name -> linear average
  bool havePalette = false;
};

Textures loadTextures(const std::vector<std::string>& wads, std::vector<std::string>* warnings) {
  Textures t;
  std::vector<glm::dvec3> palette;
  std::vector<std::string> looked;
  for (const std::string& w : wads) {
    const std::filesystem::path dir = std::filesystem::path(w).parent_path();
    for (const std::filesystem::path& c :
         {dir / "palette.lmp", dir.parent_path() / "palette.lmp"}) {
      looked.push_back(c.string());
      std::error_code ec;
      if (palette.empty() && std::filesystem::exists(c, ec)) palette = readPalette(c.string());
    }
  }
  t.havePalette = !palette.empty();
  for (const std::string& w : wads) {
    std::error_code ec;
    if (!std::filesystem::exists(w, ec)) {
      warnings->push_back(fmt::format("the texture WAD {} does not exist", w));
      continue;
    }
    for (const WadTexture& tex : readWad2(w))
      if (!t.colour.count(tex.name))
        t.colour[tex.name] = t.havePalette ? averageColour(tex, palette) : glm::dvec3(0.5);
  }
  if (!t.colour.empty() && !t.havePalette)
    warnings->push_back(fmt::format(
        "no Quake palette (palette.lmp: looked beside the WADs, {}), so texture colours are "
        "unknown and every texture is grey 0.5",
        fmt::join(looked, ", ")));
  return t;
}

// Texture WADs: --wad, else the worldspawn's "wad" key (';'-separated, relative to the map's
// folder; absolute Quake-install paths fall back to their file name beside the map).
std::vector<std::string> textureWads(const MapEntity& world, const std::string& baseDir,
                                     const MapOptions& options) {
  std::vector<std::string> wads = options.wads;
  for (const std::string& w : options.wads) {  // asked for by name: missing is an error
    std::error_code ec;
    if (!std::filesystem::is_regular_file(w, ec))
      throw InputError(w, "(--wad) does not exist or is not a file");
  }
  if (wads.empty())
    for (std::string w : [&] {
           std::vector<std::string> parts;
           std::string s = world.get("wad"), cur;
           for (char c : s + ";")
             if (c == ';') {
               if (!cur.empty()) parts.push_back(cur);
               cur.clear();
             } else {
               cur += c;
             }
           return parts;
         }()) {
      std::filesystem::path p(w);
      std::filesystem::path candidate = p.is_absolute() ? p : std::filesystem::path(baseDir) / p;
      std::error_code ec;
      if (!std::filesystem::exists(candidate, ec))
        candidate = std::filesystem::path(baseDir) / p.filename();
      wads.push_back(candidate.string());
    }
  return wads;
}

// ericw-tools' colours: "r g b", 0..255 or 0..1 (light.rst: "between 0 and 1 is also
// accepted"), read as 0..1.
glm::dvec3 parseColour(const std::string& s, const std::string& path, int line, const char* key) {
  glm::dvec3 c = parseVec3(s, path, line, key);
  if (std::max({c.x, c.y, c.z}) > 1.0) c /= 255.0;
  return c;
}

// A `mangle` (yaw pitch roll, degrees; pitch up, roll ignored) as the direction it points in,
// Quake axes (light.rst: "0 -90 0" is straight down).
glm::dvec3 mangleDirection(const std::string& s, const std::string& path, int line,
                           const char* key) {
  const glm::dvec3 m = parseVec3(s, path, line, key) * (M_PI / 180.0);
  return {std::cos(m.y) * std::cos(m.x), std::cos(m.y) * std::sin(m.x), std::sin(m.y)};
}

// The light a map asks for beyond its point lights: surface-light templates by texture, and the
// sky dome (_sunlight2 from above the horizon, _sunlight3 from below), both made emission of
// the faces by the caller.
struct MapLighting {
  std::vector<std::pair<std::string, glm::dvec3>> surfaceEmission;  // texture, exitance
  glm::dvec3 domeAbove{0.0}, domeBelow{0.0};  // _sunlight2 * colour, _sunlight3 * colour
};

// A light entity's direction when it has one: toward its `target` entity, or its `mangle`.
glm::dvec3 entityAim(const MapEntity& ent, const std::vector<MapEntity>& entities,
                     const glm::dvec3& o, const std::string& name) {
  if (const std::string* target = ent.find("target")) {
    for (const MapEntity& other : entities)
      if (other.get("targetname") == *target && other.find("origin"))
        return parseVec3(*other.find("origin"), name, other.line, "origin") - o;
  } else if (const std::string* mangle = ent.find("mangle")) {
    return mangleDirection(*mangle, name, ent.line, "mangle");
  }
  return glm::dvec3(0.0);
}

// A point or spot light entity as ericw-tools' light reads it (light.rst, "Light Entity Keys").
// `value` and `colour` are its `light` and `_color`, read by the caller.
PunctualLight pointLight(const MapEntity& ent, const std::vector<MapEntity>& entities,
                         const glm::dvec3& o, double value, const glm::dvec3& colour,
                         const std::string& name) {
  PunctualLight l;
  l.name = fmt::format("{}@{}", ent.get("classname"), ent.line);
  l.position = toLevel(o);
  l.intensity = value;
  l.color = colour;
  l.falloff = Falloff(
      std::clamp(int(parseNumber(ent.get("delay", "0"), name, ent.line, "delay")), 0, 5) + 1);
  l.wait = parseNumber(ent.get("wait", "1"), name, ent.line, "wait");
  l.angleScale = parseNumber(ent.get("_anglescale", "0.5"), name, ent.line, "_anglescale");
  l.style = int(parseNumber(ent.get("style", "0"), name, ent.line, "style"));
  // Spotlights: `angle` is the cone's full angle (default 40), `_softangle` the full-intensity
  // inner cone (default 0: a hard edge).
  const glm::dvec3 dir = entityAim(ent, entities, o, name);
  if (glm::length(dir) > 0.0) {
    l.type = LightType::Spot;
    l.direction = glm::normalize(toLevel(dir));
    const double angle = parseNumber(ent.get("angle", "40"), name, ent.line, "angle");
    const double soft = parseNumber(ent.get("_softangle", "0"), name, ent.line, "_softangle");
    l.outerCone = 0.5 * std::clamp(angle, 1.0, 359.0) * M_PI / 180.0;
    l.innerCone = soft > 0.0 ? std::min(0.5 * soft * M_PI / 180.0, l.outerCone) : l.outerCone;
  }
  return l;
}

// A sun (light.rst: worldspawn _sunlight, _sun_mangle, _sunlight_color, _anglescale; or a light
// entity with _sun 1, its light, mangle or target and _color): directional, through sky only.
PunctualLight sunLight(double value, const glm::dvec3& colour, const glm::dvec3& shinesToward,
                       double angleScale, std::string lightName) {
  PunctualLight l;
  l.name = std::move(lightName);
  l.type = LightType::Directional;
  l.intensity = value;
  l.color = colour;
  l.direction = glm::normalize(toLevel(shinesToward));
  l.angleScale = angleScale;
  l.falloff = Falloff::QuakeInfinite;
  l.throughSky = true;
  return l;
}

// Worldspawn's sun and dome keys.
void readWorldspawnSky(const MapEntity& w, const std::string& name, Level* level,
                       MapLighting* out) {
  auto number = [&](const char* key, const char* otherwise) {
    return parseNumber(w.get(key, otherwise), name, w.line, key);
  };
  auto colour = [&](const char* key, const char* alias) {
    const std::string* c = w.find(key);
    if (!c && alias) c = w.find(alias);
    return c ? parseColour(*c, name, w.line, key) : glm::dvec3(1.0);
  };
  const double angleScale = w.find("_anglesense") && !w.find("_anglescale")
                                ? number("_anglesense", "0.5")
                                : number("_anglescale", "0.5");
  if (const double sun = number("_sunlight", "0"); sun != 0.0) {
    const std::string* m = w.find("_sun_mangle");
    if (!m) m = w.find("_sunlight_mangle");
    const glm::dvec3 dir =
        m ? mangleDirection(*m, name, w.line, "_sun_mangle") : glm::dvec3(0, 0, -1);
    level->lights.push_back(
        sunLight(sun, colour("_sunlight_color", nullptr), dir, angleScale, "sun (worldspawn)"));
    if (number("_sunlight_penumbra", "0") > 0.0)
      level->warnings.push_back(
          "_sunlight_penumbra is not simulated: the sun is a hard-edged directional light");
  }
  out->domeAbove = number("_sunlight2", "0") * colour("_sunlight_color2", "_sunlight2_color");
  out->domeBelow = number("_sunlight3", "0") * colour("_sunlight_color3", "_sunlight3_color");
}

// Point entities: the player start's view, the light entities, the surface-light templates.
MapLighting readPointEntities(const std::vector<MapEntity>& entities, const std::string& name,
                              Level* out) {
  Level& level = *out;
  MapLighting lighting;
  readWorldspawnSky(entities[0], name, out, &lighting);
  for (const MapEntity& ent : entities) {
    const std::string cls = ent.get("classname");
    const std::string* origin = ent.find("origin");
    if (!origin || cls.rfind("light", 0) != 0) {
      if (origin && cls == "info_player_start" && level.cameras.empty()) {
        const glm::dvec3 o = parseVec3(*origin, name, ent.line, "origin");
        Camera c;
        c.name = "info_player_start";
        c.position = toLevel(o + glm::dvec3(0, 0, 22));  // Quake's eye height above the origin
        const double yaw =
            parseNumber(ent.get("angle", "0"), name, ent.line, "angle") * M_PI / 180.0;
        c.forward = toLevel({std::cos(yaw), std::sin(yaw), 0.0});
        c.up = {0, 1, 0};
        c.yfov = 1.2;
        c.znear = 1.0;
        level.cameras.push_back(c);
      }
      continue;
    }
    const glm::dvec3 o = parseVec3(*origin, name, ent.line, "origin");
    const double value = parseNumber(ent.get("light", "300"), name, ent.line, "light");
    const glm::dvec3 colour = ent.find("_color")
                                  ? parseColour(ent.get("_color"), name, ent.line, "_color")
                                  : glm::dvec3(1.0);
    if (ent.get("_nostaticlight") == "1") continue;
    if (const std::string* tex = ent.find("_surface")) {
      // ericw-tools' surface-light template: the faces of its texture emit. Its own origin is
      // nowhere in particular (often outside the map); it is not a point light.
      lighting.surfaceEmission.push_back({lower(*tex), value * colour});
    } else if (ent.get("_sun") == "1") {
      glm::dvec3 dir = entityAim(ent, entities, o, name);
      if (!(glm::length(dir) > 0.0)) dir = {0, 0, -1};
      level.lights.push_back(
          sunLight(value, colour, dir,
                   parseNumber(ent.get("_anglescale", "0.5"), name, ent.line, "_anglescale"),
                   fmt::format("sun {}@{}", cls, ent.line)));
    } else if (ent.get("_sunlight2") == "1") {
      lighting.domeAbove = value * colour;
    } else if (ent.get("_sunlight3") == "1") {
      lighting.domeBelow = value * colour;
    } else {
      level.lights.push_back(pointLight(ent, entities, o, value, colour, name));
    }
  }
  return lighting;
}

// Emission of the faces the map makes emit, in its light units as exitance:
// - a surface-light template's texture: exitance light * _color, so that a point just in front
//   of a large emitting face receives irradiance equal to the template's `light` (ericw-tools
//   scatters copies of the template over the faces instead; an area emitter is what those copies
//   approximate, and the radiosity solve bounces it like any emitter);
// - sky faces under a dome (_sunlight2 above the horizon, _sunlight3 below): a uniform sky seen
//   through a window gives exactly the light of the window emitting that radiance (radiance is
//   constant along rays), so a sky face of inward normal n emits what comes from its part of the
//   sky: of a Lambertian emitter's flux, the share travelling downward (coming from above the
//   horizon) is (1 - n.y) / 2, the rest (1 + n.y) / 2 (y up). A point under a large sky ceiling
//   then receives _sunlight2.
void applySkyAndSurfaceLights(const MapLighting& lighting, const std::vector<glm::dvec3>& skyNormal,
                              Level* level) {
  std::vector<std::string> liquid, absent;
  for (const auto& [tex, e] : lighting.surfaceEmission) {
    bool found = false;
    for (Material& m : level->materials)
      if (m.name == tex) {
        m.emission += e;
        found = true;
      }
    if (!found) (tex.rfind('*', 0) == 0 ? liquid : absent).push_back(tex);
  }
  for (size_t k = 0; k < level->materials.size(); ++k) {
    Material& m = level->materials[k];
    if (!m.sky) continue;
    const double down = 0.5 * (1.0 - skyNormal[k].y);
    m.emission += down * lighting.domeAbove + (1.0 - down) * lighting.domeBelow;
  }
  if (!liquid.empty())
    level->warnings.push_back(
        fmt::format("surface lights on liquid textures ({}) emit nothing: liquids are not baked",
                    fmt::join(liquid, ", ")));
  if (!absent.empty())
    level->warnings.push_back(
        fmt::format("surface lights name textures no visible face has ({}): they emit nothing",
                    fmt::join(absent, ", ")));
}

}  // namespace

std::vector<MapEntity> parseQuakeMap(const std::string& text, const std::string& path) {
  return Parser(text, path).run();
}

Level loadQuakeMapFromMemory(const std::string& name, const std::string& text,
                             const std::string& baseDir, const MapOptions& options) {
  Level level;
  level.path = name;
  const std::vector<MapEntity> entities = parseQuakeMap(text, name);
  const MapEntity& world = entities[0];
  if (world.get("classname") != "worldspawn")
    throw InputError(name, fmt::format("line {}: the first entity is '{}', not worldspawn",
                                       world.line, world.get("classname")));
  const std::vector<std::string> wads = textureWads(world, baseDir, options);
  const Textures textures = loadTextures(wads, &level.warnings);

  std::map<std::string, MaterialId> materialOf;
  std::map<std::string, NodeId> worldNodeOf;
  std::vector<std::string> missing;
  // Sky faces get one material per plane normal: the dome's emission depends on which way a
  // face looks (applySkyAndSurfaceLights).
  std::vector<glm::dvec3> skyNormal;  // per material
  auto material = [&](const std::string& tex, const glm::dvec3& normal) {
    const bool sky = tex.rfind("sky", 0) == 0;
    const std::string key =
        sky ? fmt::format("{}|{},{},{}", tex, normal.x, normal.y, normal.z) : tex;
    auto it = materialOf.find(key);
    if (it != materialOf.end()) return it->second;
    Material m;
    m.name = tex;
    auto c = textures.colour.find(tex);
    if (c != textures.colour.end()) {
      m.reflectance = c->second;
    } else {
      m.reflectance = glm::dvec3(0.5);
      if (!wads.empty()) missing.push_back(tex);
    }
    if (sky) {  // sky absorbs: light leaves the level there
      m.reflectance = glm::dvec3(0.0);
      m.sky = true;
    }
    level.materials.push_back(m);
    skyNormal.push_back(sky ? normal : glm::dvec3(0.0));
    return materialOf[key] = MaterialId(level.materials.size() - 1);
  };
  auto node = [&](const std::string& nodeName) {
    level.nodes.push_back({nodeName, uint32_t(level.nodes.size()), glm::dmat4(1.0)});
    return NodeId(level.nodes.size() - 1);
  };

  // Every brush of every entity, in file order. World brushes hide the faces of every brush
  // inside them (a door's edge buried in its frame); a brush entity's brushes (doors, lifts,
  // which move) hide only their own entity's faces, so the world stays sealed by itself, as a
  // map compiler keeps it.
  std::vector<Brush> brushes;
  std::vector<size_t> brushEntity;
  for (size_t e = 0; e < entities.size(); ++e) {
    const MapEntity& ent = entities[e];
    ++level.stats.mapEntities;
    if (ent.get("classname").rfind("light", 0) == 0) ++level.stats.mapLightEntities;
    // Trigger volumes are never drawn (Quake's InitTrigger clears their model), whatever
    // texture the editor gave them: they neither show nor hide nor shadow anything.
    const bool trigger = ent.get("classname").rfind("trigger_", 0) == 0;
    for (const MapBrush& mb : ent.brushes) {
      brushes.push_back(makeBrush(mb, name));
      if (trigger) brushes.back().contents = Contents::NonVisual;
      brushEntity.push_back(e);
    }
  }
  level.stats.mapBrushes = brushes.size();
  for (const Brush& b : brushes) {
    if (b.contents != Contents::Solid) continue;
    ConvexVolume v;
    for (const BrushFace& f : b.faces)
      v.planes.push_back(glm::dvec4(toLevel(f.plane.n), f.plane.d));
    const glm::dvec3 a = toLevel(b.lo), c = toLevel(b.hi);
    v.lo = glm::min(a, c);
    v.hi = glm::max(a, c);
    level.solids.push_back(std::move(v));
  }
  std::map<size_t, NodeId> entityNode;
  for (size_t b = 0; b < brushes.size(); ++b) {
    if (brushes[b].contents == Contents::NonVisual) {
      ++level.stats.mapSkippedBrushes;
      continue;
    }
    if (brushes[b].contents == Contents::Liquid) {  // not solid, casts no shadow: not baked
      ++level.stats.mapLiquidBrushes;
      continue;
    }
    const size_t e = brushEntity[b];
    for (const BrushFace& f : brushes[b].faces) {
      if (f.winding.empty() || nonVisualTexture(f.texture)) continue;
      const MaterialId m = material(f.texture, toLevel(f.plane.n));
      NodeId n = 0;
      if (e == 0) {
        auto it = worldNodeOf.find(f.texture);
        n = it != worldNodeOf.end() ? it->second : (worldNodeOf[f.texture] = node(f.texture));
      } else {
        auto it = entityNode.find(e);
        const std::string cls = entities[e].get("classname", "entity");
        n = it != entityNode.end() ? it->second
                                   : (entityNode[e] = node(fmt::format("{}_{}", cls, e)));
      }
      for (const Poly& part : visibleParts(brushes, brushEntity, b, f)) {
        ++level.stats.mapFaces;
        for (size_t k = 1; k + 1 < part.size(); ++k) {
          for (const glm::dvec3& q : {part[0], part[k], part[k + 1]})
            level.cornerPosition.push_back(toLevel(q));
          level.triangleNode.push_back(n);
          level.triangleMaterial.push_back(m);
        }
      }
    }
  }
  level.cornerUV[0].assign(level.cornerPosition.size(), glm::dvec2(0.0));
  level.cornerUV[1] = level.cornerUV[0];
  if (level.triangleNode.empty()) throw InputError(name, "has no visible brush faces");
  std::sort(missing.begin(), missing.end());
  missing.erase(std::unique(missing.begin(), missing.end()), missing.end());
  if (!missing.empty())
    level.warnings.push_back(fmt::format("{} textures are in none of the WADs ({}): grey 0.5",
                                         missing.size(), fmt::join(missing, ", ")));

  applySkyAndSurfaceLights(readPointEntities(entities, name, &level), skyNormal, &level);
  level.updateBounds();
  level.positionNoise = 0.0;  // exact doubles from integer planes, snapped
  level.isQuakeMap = true;
  level.metresPerUnit = 0.0254;
  level.unitName = "Quake unit (taken as 1 inch)";
  return level;
}

Level loadQuakeMap(const std::string& path, const MapOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot be opened for reading");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string dir = std::filesystem::path(path).parent_path().string();
  return loadQuakeMapFromMemory(path, text, dir.empty() ? "." : dir, options);
}

}  // namespace baker
