// TOML onto dem.v1.Case by protobuf reflection: the proto is the schema, so a field added to
// the proto is a key of the case file with no code here, and an unknown key is an error that
// can list the known ones.
#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>
#include <toml++/toml.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <string>

#include "case_internal.hpp"
#include "dem/service/case.hpp"

namespace dem::service {
namespace {

using google::protobuf::Descriptor;
using google::protobuf::EnumValueDescriptor;
using google::protobuf::FieldDescriptor;
using google::protobuf::Message;
using google::protobuf::Reflection;

std::string where(const toml::source_region& r) {
  std::ostringstream s;
  if (r.path) s << *r.path;
  s << ':' << r.begin.line << ':' << r.begin.column;
  return s.str();
}

std::string type_name(const toml::node& v) {
  switch (v.type()) {
    case toml::node_type::table:
      return "table";
    case toml::node_type::array:
      return "array";
    case toml::node_type::string:
      return "string";
    case toml::node_type::integer:
      return "integer";
    case toml::node_type::floating_point:
      return "float";
    case toml::node_type::boolean:
      return "boolean";
    case toml::node_type::date:
      return "date";
    case toml::node_type::time:
      return "time";
    case toml::node_type::date_time:
      return "date-time";
    default:
      return "nothing";
  }
}

// What was found, short enough for a one-line message.
std::string found(const toml::node& v) {
  std::string s = type_name(v);
  if (auto i = v.as_integer()) return s + " " + std::to_string(i->get());
  if (auto f = v.as_floating_point()) return s + " " + format_number(f->get());
  if (auto b = v.as_boolean()) return s + (b->get() ? " true" : " false");
  if (auto str = v.as_string()) {
    std::string text = str->get();
    if (text.size() > 40) text = text.substr(0, 37) + "...";
    return s + " \"" + text + "\"";
  }
  return s;
}

std::string expected(const FieldDescriptor* f) {
  switch (f->cpp_type()) {
    case FieldDescriptor::CPPTYPE_DOUBLE:
    case FieldDescriptor::CPPTYPE_FLOAT:
      return "a number";
    case FieldDescriptor::CPPTYPE_INT32:
      return "an integer (int32)";
    case FieldDescriptor::CPPTYPE_INT64:
      return "an integer (int64)";
    case FieldDescriptor::CPPTYPE_UINT32:
      return "a non-negative integer (uint32)";
    case FieldDescriptor::CPPTYPE_UINT64:
      return "a non-negative integer (uint64)";
    case FieldDescriptor::CPPTYPE_BOOL:
      return "true or false";
    case FieldDescriptor::CPPTYPE_STRING:
      return "a string";
    case FieldDescriptor::CPPTYPE_ENUM: {
      std::string names;
      const auto* e = f->enum_type();
      for (int i = 0; i < e->value_count(); ++i)
        names += (i ? ", \"" : "\"") + e->value(i)->name() + "\"";
      return "one of " + names;
    }
    case FieldDescriptor::CPPTYPE_MESSAGE:
      return "a table";
  }
  return "?";
}

[[noreturn]] void wrong_type(const std::string& path, const FieldDescriptor* f, const toml::node& v,
                             const std::string& why = {}) {
  std::string what = expected(f);
  if (f->is_repeated())
    what = f->cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE ? "an array of tables"
                                                             : "an array, each item " + what;
  throw CaseError(
      path, "expected " + what + ", found " + found(v) + why + " (" + where(v.source()) + ")");
}

// A few edits away from a known key: most unknown keys are typos.
std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] != b[j - 1])});
      diagonal = up;
    }
  }
  return row[b.size()];
}

[[noreturn]] void unknown_key(const std::string& path, const std::string& key,
                              const std::string& table_label, const Descriptor* d,
                              const toml::source_region& at) {
  std::string known, suggestion;
  std::size_t best = 3;  // suggest only within two edits
  for (int i = 0; i < d->field_count(); ++i) {
    const std::string& name = d->field(i)->name();
    known += (i ? ", " : "") + name;
    if (const std::size_t e = edit_distance(key, name); e < best) {
      best = e;
      suggestion = name;
    }
  }
  throw CaseError(path,
                  "unknown key" +
                      (suggestion.empty() ? std::string() : " (did you mean " + suggestion + "?)") +
                      "; known keys of " + table_label + ": " + known + " (" + where(at) + ")");
}

void set_scalar(Message& m, const FieldDescriptor* f, const toml::node& v,
                const std::string& path) {
  const Reflection* r = m.GetReflection();
  const bool rep = f->is_repeated();
  switch (f->cpp_type()) {
    case FieldDescriptor::CPPTYPE_DOUBLE:
    case FieldDescriptor::CPPTYPE_FLOAT: {
      double x;
      if (auto i = v.as_integer())
        x = static_cast<double>(i->get());
      else if (auto d = v.as_floating_point())
        x = d->get();
      else
        wrong_type(path, f, v);
      if (f->cpp_type() == FieldDescriptor::CPPTYPE_DOUBLE)
        rep ? r->AddDouble(&m, f, x) : r->SetDouble(&m, f, x);
      else
        rep ? r->AddFloat(&m, f, static_cast<float>(x)) : r->SetFloat(&m, f, static_cast<float>(x));
      return;
    }
    case FieldDescriptor::CPPTYPE_INT32:
    case FieldDescriptor::CPPTYPE_INT64:
    case FieldDescriptor::CPPTYPE_UINT32:
    case FieldDescriptor::CPPTYPE_UINT64: {
      auto i = v.as_integer();
      if (!i) {
        // A float for an integer field is refused rather than truncated: 2.5 threads is a typo.
        wrong_type(path, f, v, v.is_floating_point() ? "; write it without a decimal point" : "");
      }
      const std::int64_t x = i->get();
      const auto type = f->cpp_type();
      const bool is_unsigned =
          type == FieldDescriptor::CPPTYPE_UINT32 || type == FieldDescriptor::CPPTYPE_UINT64;
      if (is_unsigned && x < 0)
        throw CaseError(path, std::to_string(x) + " is negative; expected " + expected(f) + " (" +
                                  where(v.source()) + ")");
      const bool is_32 =
          type == FieldDescriptor::CPPTYPE_INT32 || type == FieldDescriptor::CPPTYPE_UINT32;
      if (is_32) {
        const std::int64_t lo = is_unsigned ? 0 : std::numeric_limits<std::int32_t>::min();
        const std::int64_t hi = is_unsigned ? std::numeric_limits<std::uint32_t>::max()
                                            : std::numeric_limits<std::int32_t>::max();
        if (x < lo || x > hi)
          throw CaseError(path, std::to_string(x) + " does not fit; expected " + expected(f) +
                                    " (" + where(v.source()) + ")");
      }
      switch (type) {
        case FieldDescriptor::CPPTYPE_INT32:
          rep ? r->AddInt32(&m, f, static_cast<std::int32_t>(x))
              : r->SetInt32(&m, f, static_cast<std::int32_t>(x));
          break;
        case FieldDescriptor::CPPTYPE_INT64:
          rep ? r->AddInt64(&m, f, x) : r->SetInt64(&m, f, x);
          break;
        case FieldDescriptor::CPPTYPE_UINT32:
          rep ? r->AddUInt32(&m, f, static_cast<std::uint32_t>(x))
              : r->SetUInt32(&m, f, static_cast<std::uint32_t>(x));
          break;
        default:
          rep ? r->AddUInt64(&m, f, static_cast<std::uint64_t>(x))
              : r->SetUInt64(&m, f, static_cast<std::uint64_t>(x));
      }
      return;
    }
    case FieldDescriptor::CPPTYPE_BOOL: {
      auto b = v.as_boolean();
      if (!b) wrong_type(path, f, v);
      rep ? r->AddBool(&m, f, b->get()) : r->SetBool(&m, f, b->get());
      return;
    }
    case FieldDescriptor::CPPTYPE_STRING: {
      auto s = v.as_string();
      if (!s) wrong_type(path, f, v);
      rep ? r->AddString(&m, f, s->get()) : r->SetString(&m, f, s->get());
      return;
    }
    case FieldDescriptor::CPPTYPE_ENUM: {
      const EnumValueDescriptor* e = nullptr;
      if (auto s = v.as_string()) e = f->enum_type()->FindValueByName(s->get());
      if (!e) wrong_type(path, f, v);
      rep ? r->AddEnum(&m, f, e) : r->SetEnum(&m, f, e);
      return;
    }
    case FieldDescriptor::CPPTYPE_MESSAGE:
      break;
  }
  wrong_type(path, f, v);
}

void walk_table(const toml::table& t, Message& m, const std::string& path,
                const std::string& label) {
  const Descriptor* d = m.GetDescriptor();
  const Reflection* r = m.GetReflection();
  for (auto&& [key, value] : t) {
    const std::string name(key.str());
    const std::string child = path.empty() ? name : path + "." + name;
    const FieldDescriptor* f = d->FindFieldByName(name);
    if (!f) unknown_key(child, name, label, d, key.source());
    if (f->is_map()) throw CaseError(child, "map fields are not supported in TOML");
    if (f->cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE) {
      if (f->is_repeated()) {
        // [[initial.grains]] or grains = [{x = 1, ...}, ...]
        const toml::array* a = value.as_array();
        if (!a) wrong_type(child, f, value);
        for (std::size_t i = 0; i < a->size(); ++i) {
          const toml::node& item = (*a)[i];
          const std::string item_path = child + "[" + std::to_string(i) + "]";
          const toml::table* it = item.as_table();
          if (!it)
            throw CaseError(item_path, "expected a table, found " + found(item) + " (" +
                                           where(item.source()) + ")");
          walk_table(*it, *r->AddMessage(&m, f), item_path, "[[" + child + "]]");
        }
      } else {
        const toml::table* sub = value.as_table();
        if (!sub) wrong_type(child, f, value);
        walk_table(*sub, *r->MutableMessage(&m, f), child, "[" + child + "]");
      }
    } else if (f->is_repeated()) {
      const toml::array* a = value.as_array();
      if (!a) wrong_type(child, f, value);
      for (std::size_t i = 0; i < a->size(); ++i)
        set_scalar(m, f, (*a)[i], child + "[" + std::to_string(i) + "]");
    } else {
      set_scalar(m, f, value, child);
    }
  }
}

}  // namespace

dem::v1::Case parse_case_toml(std::string_view text, std::string_view source) {
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    throw CaseError("", where(e.source()) + ": " + std::string(e.description()));
  }
  dem::v1::Case c;
  walk_table(root, c, "", "the top level");
  return c;
}

}  // namespace dem::service
