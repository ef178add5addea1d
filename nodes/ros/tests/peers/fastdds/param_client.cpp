// A `ros2 param` of its own on Fast DDS (C++ API, Debian's libfastrtps 2.9), on the
// rcl_interfaces types that `fastddsgen` made from the IDL our code generator emits from the
// Jazzy `.srv` / `.msg` files (tests/peers/mod.rs builds it). It calls a node's parameter
// services as rmw_fastrtps maps them (topics rq/<node>/<service>Request and
// rr/<node>/<service>Reply, types rcl_interfaces::srv::dds_::<Service>_Request_ / _Response_,
// the request id travelling as the samples' related sample identity) and listens to
// /parameter_events. The same sequence of calls and the same JSON document as the Cyclone DDS
// client (tests/python/param_client.py):
//
//   param_client NODE TIMEOUT_S          the simulator's parameters: list, get, get types,
//                                        describe, refused and accepted sets, the event
//   param_client survey NODE TIMEOUT_S   any node's: every name, its value and whether it is
//                                        read-only, and a set of the first one to its own
//                                        value (refused when read-only)
//   param_client set NODE NAME VALUE TIMEOUT_S
//                                        sets a string parameter: its value before, the
//                                        result, its value after
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/common/WriteParams.h>

#include "rcl_interfaces/msg/ParameterEventPubSubTypes.h"
#include "rcl_interfaces/srv/DescribeParametersPubSubTypes.h"
#include "rcl_interfaces/srv/GetParameterTypesPubSubTypes.h"
#include "rcl_interfaces/srv/GetParametersPubSubTypes.h"
#include "rcl_interfaces/srv/ListParametersPubSubTypes.h"
#include "rcl_interfaces/srv/SetParametersAtomicallyPubSubTypes.h"
#include "rcl_interfaces/srv/SetParametersPubSubTypes.h"

using namespace eprosima::fastdds::dds;
namespace msg = rcl_interfaces::msg::dds_;
namespace srv = rcl_interfaces::srv::dds_;
using Clock = std::chrono::steady_clock;

// rcl_interfaces/msg/ParameterType.
enum : uint8_t { NOT_SET = 0, BOOL = 1, INTEGER = 2, DOUBLE = 3, STRING = 4, STRING_ARRAY = 9 };

static double now_s() { return std::chrono::duration<double>(Clock::now().time_since_epoch()).count(); }

static void sleep_ms(int ms) { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); }

template <class T> static T *must(T *p, const char *what) {
    if (!p) {
        std::fprintf(stderr, "fastdds param client: cannot create the %s\n", what);
        std::exit(2);
    }
    return p;
}

static std::string json_string(const std::string &s) {
    std::string out = "\"";
    for (unsigned char c : s) {
        if (c == '"' || c == '\\') {
            out += '\\';
            out += static_cast<char>(c);
        } else if (c < 0x20) {
            char b[8];
            std::snprintf(b, sizeof b, "\\u%04x", c);
            out += b;
        } else {
            out += static_cast<char>(c);
        }
    }
    return out + "\"";
}

// A double as JSON, always with a point or an exponent (0.0 stays a float: "0.0", not "0").
static std::string num(double v) {
    char b[40];
    std::snprintf(b, sizeof b, "%.17g", v);
    std::string s = b;
    if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
    return s;
}

template <class T, class F> static std::string list(const std::vector<T> &items, F item) {
    std::string out = "[";
    for (size_t i = 0; i < items.size(); i++) out += (i ? "," : "") + item(items[i]);
    return out + "]";
}

static std::string strings(const std::vector<std::string> &v) { return list(v, json_string); }

// A value as JSON: null when not set (or of a type this client does not print).
static std::string plain(const msg::ParameterValue_ &v) {
    switch (v.type()) {
    case BOOL: return v.bool_value() ? "true" : "false";
    case INTEGER: return std::to_string(v.integer_value());
    case DOUBLE: return num(v.double_value());
    case STRING: return json_string(v.string_value());
    case STRING_ARRAY: return strings(v.string_array_value());
    default: return "null";
    }
}

// A set's result as JSON: [successful, reason].
static std::string result(const msg::SetParametersResult_ &x) {
    return std::string("[") + (x.successful() ? "true" : "false") + "," + json_string(x.reason()) + "]";
}

// Prints the JSON document, leaves the domain and ends the program.
static int finish(DomainParticipant *dp, const std::ostringstream &out) {
    std::printf("%s\n", out.str().c_str());
    std::fflush(stdout);
    dp->delete_contained_entities();
    DomainParticipantFactory::get_instance()->delete_participant(dp);
    return 0;
}

static msg::Parameter_ param(const std::string &name, uint8_t type, double x, long long i = 0) {
    msg::Parameter_ p;
    p.name(name);
    p.value().type(type);
    if (type == DOUBLE) p.value().double_value(x);
    if (type == INTEGER) p.value().integer_value(i);
    return p;
}

// The QoS of our nodes' parameter services (`qos::services`): reliable, volatile, keep last 10;
// from a reader's or a writer's default QoS.
template <class Qos> static Qos services_qos(Qos q) {
    q.reliability().kind = RELIABLE_RELIABILITY_QOS;
    q.durability().kind = VOLATILE_DURABILITY_QOS;
    q.history().kind = KEEP_LAST_HISTORY_QOS;
    q.history().depth = 10;
    return q;
}

static DataReaderQos reader_qos() { return services_qos(DATAREADER_QOS_DEFAULT); }

static DataWriterQos writer_qos() { return services_qos(DATAWRITER_QOS_DEFAULT); }

// One service's request writer and reply reader.
template <class Req, class ReqType, class Resp, class RespType> class Service {
  public:
    Service(DomainParticipant *dp, Publisher *pub, Subscriber *sub, const std::string &node, const std::string &name)
        : req_type_(new ReqType()), resp_type_(new RespType()) {
        req_type_.register_type(dp);
        resp_type_.register_type(dp);
        Topic *rq = must(dp->create_topic("rq" + node + "/" + name + "Request", req_type_.get_type_name(),
                                          TOPIC_QOS_DEFAULT),
                         "request topic");
        Topic *rr = must(
            dp->create_topic("rr" + node + "/" + name + "Reply", resp_type_.get_type_name(), TOPIC_QOS_DEFAULT),
            "reply topic");
        writer_ = must(pub->create_datawriter(rq, writer_qos()), "request writer");
        reader_ = must(sub->create_datareader(rr, reader_qos()), "reply reader");
    }

    // Sends `request` (again every `resend` s until a reply, when `resend` > 0: a request sent
    // before discovery matched both ways is lost) and returns whether a reply to it came by
    // `deadline`. As rmw_fastrtps does, the request names our reply reader in its related
    // sample identity; a reply's related sample identity names that reader (or our request
    // writer) and the request's sequence number.
    bool call(Req &request, Resp &reply, double deadline, double resend = 0.0) {
        sleep_ms(50);
        drain();
        double sent = 0.0;
        std::vector<eprosima::fastrtps::rtps::SequenceNumber_t> sent_numbers;
        while (now_s() < deadline) {
            if (sent == 0.0 || (resend > 0.0 && now_s() - sent > resend)) {
                eprosima::fastrtps::rtps::WriteParams params;
                params.related_sample_identity().writer_guid() = reader_->guid();
                if (!writer_->write(&request, params)) {
                    std::fprintf(stderr, "fastdds param client: a request write failed\n");
                    std::exit(3);
                }
                sent_numbers.push_back(params.sample_identity().sequence_number());
                sent = now_s();
            }
            SampleInfo info;
            while (reader_->take_next_sample(&reply, &info) == ReturnCode_t::RETCODE_OK) {
                if (!info.valid_data) continue;
                const auto &related = info.related_sample_identity;
                if (related.writer_guid() != reader_->guid() && related.writer_guid() != writer_->guid()) continue;
                for (auto &n : sent_numbers)
                    if (n == related.sequence_number()) return true;
            }
            sleep_ms(5);
        }
        return false;
    }

  private:
    void drain() {
        Resp r;
        SampleInfo info;
        while (reader_->take_next_sample(&r, &info) == ReturnCode_t::RETCODE_OK) {
        }
    }

    TypeSupport req_type_, resp_type_;
    DataWriter *writer_;
    DataReader *reader_;
};

#define SERVICE(Name)                                                                                                  \
    Service<srv::Name##_Request_, srv::Name##_Request_PubSubType, srv::Name##_Response_,                              \
            srv::Name##_Response_PubSubType>

int main(int argc, char **argv) {
    const bool survey = argc == 4 && std::string(argv[1]) == "survey";
    const bool set_one = argc == 6 && std::string(argv[1]) == "set";
    if (argc != 3 && !survey && !set_one) {
        std::fprintf(stderr, "usage: %s NODE TIMEOUT_S | %s survey NODE TIMEOUT_S | %s set NODE NAME VALUE TIMEOUT_S\n",
                     argv[0], argv[0], argv[0]);
        return 2;
    }
    const std::string node = argv[survey || set_one ? 2 : 1];
    const double deadline = now_s() + std::atof(argv[survey ? 3 : set_one ? 5 : 2]);
    DomainParticipant *dp =
        must(DomainParticipantFactory::get_instance()->create_participant(0, PARTICIPANT_QOS_DEFAULT), "participant");
    Publisher *pub = must(dp->create_publisher(PUBLISHER_QOS_DEFAULT), "publisher");
    Subscriber *sub = must(dp->create_subscriber(SUBSCRIBER_QOS_DEFAULT), "subscriber");
    TypeSupport event_type(new msg::ParameterEvent_PubSubType());
    event_type.register_type(dp);
    Topic *event_topic =
        must(dp->create_topic("rt/parameter_events", event_type.get_type_name(), TOPIC_QOS_DEFAULT), "topic");
    DataReader *events = must(sub->create_datareader(event_topic, reader_qos()), "events reader");
    SERVICE(ListParameters) lst(dp, pub, sub, node, "list_parameters");
    SERVICE(GetParameters) get(dp, pub, sub, node, "get_parameters");
    SERVICE(GetParameterTypes) types(dp, pub, sub, node, "get_parameter_types");
    SERVICE(DescribeParameters) desc(dp, pub, sub, node, "describe_parameters");
    SERVICE(SetParameters) set(dp, pub, sub, node, "set_parameters");
    SERVICE(SetParametersAtomically) atomic(dp, pub, sub, node, "set_parameters_atomically");

    std::ostringstream out;
    if (set_one) {
        const std::string name = argv[3];
        srv::GetParameters_Request_ gq;
        srv::GetParameters_Response_ gr;
        gq.names({name});
        const bool before = get.call(gq, gr, deadline, 1.0);
        out << "{\"before\":" << (before ? list(gr.values(), plain) : "null");
        srv::SetParameters_Request_ sq;
        srv::SetParameters_Response_ sr;
        msg::Parameter_ p;
        p.name(name);
        p.value().type(STRING);
        p.value().string_value(argv[4]);
        sq.parameters({p});
        const bool done = before && set.call(sq, sr, deadline, 1.0);
        out << ",\"result\":" << (done ? list(sr.results(), result) : "null");
        const bool after = done && get.call(gq, gr, deadline, 1.0);
        out << ",\"after\":" << (after ? list(gr.values(), plain) : "null") << "}";
        return finish(dp, out);
    }
    if (survey) {
        srv::ListParameters_Request_ lq;
        srv::ListParameters_Response_ lr;
        const bool listed = lst.call(lq, lr, deadline, 1.0);
        const std::vector<std::string> names = listed ? lr.result().names() : std::vector<std::string>{};
        out << "{\"names\":" << (listed ? strings(names) : "null");
        srv::GetParameters_Request_ gq;
        srv::GetParameters_Response_ gr;
        gq.names(names);
        const bool got = listed && get.call(gq, gr, deadline, 1.0);
        out << ",\"values\":" << (got ? list(gr.values(), plain) : "null");
        srv::DescribeParameters_Request_ dq;
        srv::DescribeParameters_Response_ dr;
        dq.names(names);
        const bool described = listed && desc.call(dq, dr, deadline, 1.0);
        out << ",\"read_only\":"
            << (described ? list(dr.descriptors(),
                                 [](const msg::ParameterDescriptor_ &d) {
                                     return std::string(d.read_only() ? "true" : "false");
                                 })
                          : "null")
            << ",\"descriptions\":"
            << (described ? list(dr.descriptors(), [](const msg::ParameterDescriptor_ &d) { return json_string(d.description()); })
                          : "null");
        std::string refused = "null";
        if (got && !names.empty()) {
            srv::SetParameters_Request_ sq;
            srv::SetParameters_Response_ sr;
            msg::Parameter_ p;
            p.name(names[0]);
            p.value(gr.values()[0]);
            sq.parameters({p});
            if (set.call(sq, sr, deadline, 1.0))
                refused = list(sr.results(), result);
        }
        out << ",\"set_first\":" << refused << "}";
        return finish(dp, out);
    }
    // Until discovery has matched both ways, requests are lost: resend the idempotent ones.
    {
        srv::ListParameters_Request_ q;
        srv::ListParameters_Response_ r;
        q.depth(0);
        const bool ok = lst.call(q, r, deadline, 1.0);
        out << "{\"names\":" << (ok ? strings(r.result().names()) : "null")
            << ",\"prefixes\":" << (ok ? strings(r.result().prefixes()) : "null");
        q.prefixes({"node"});
        q.depth(1);
        const bool ok2 = lst.call(q, r, deadline, 1.0);
        out << ",\"node_names\":" << (ok2 ? strings(r.result().names()) : "null");
    }
    const std::vector<std::string> asked = {"node.real_time_factor", "node.episodes", "node.control_topic", "seed",
                                            "no.such"};
    {
        srv::GetParameters_Request_ q;
        srv::GetParameters_Response_ r;
        q.names(asked);
        const bool ok = get.call(q, r, deadline, 1.0);
        out << ",\"values\":" << (ok ? list(r.values(), plain) : "null");
    }
    {
        srv::GetParameterTypes_Request_ q;
        srv::GetParameterTypes_Response_ r;
        q.names(asked);
        const bool ok = types.call(q, r, deadline, 1.0);
        out << ",\"types\":"
            << (ok ? list(r.types(), [](uint8_t t) { return std::to_string(static_cast<int>(t)); }) : "null");
    }
    {
        srv::DescribeParameters_Request_ q;
        srv::DescribeParameters_Response_ r;
        q.names({"node.real_time_factor", "node.episodes", "reward.phi"});
        const bool ok = desc.call(q, r, deadline, 1.0);
        auto descriptor = [](const msg::ParameterDescriptor_ &d) {
            return "{\"name\":" + json_string(d.name()) + ",\"type\":" + std::to_string(static_cast<int>(d.type())) +
                   ",\"description\":" + json_string(d.description()) +
                   ",\"additional_constraints\":" + json_string(d.additional_constraints()) +
                   ",\"read_only\":" + (d.read_only() ? "true" : "false") + ",\"floating_point_range\":" +
                   list(d.floating_point_range(),
                        [](const msg::FloatingPointRange_ &x) {
                            return "[" + num(x.from_value()) + "," + num(x.to_value()) + "]";
                        }) +
                   ",\"integer_range\":" +
                   list(d.integer_range(),
                        [](const msg::IntegerRange_ &x) {
                            return "[" + std::to_string(x.from_value()) + "," + std::to_string(x.to_value()) + "]";
                        }) +
                   "}";
        };
        out << ",\"descriptors\":" << (ok ? list(r.descriptors(), descriptor) : "null");
    }
    {
        // Refused: read-only, out of range, wrong type, undeclared.
        srv::SetParameters_Request_ q;
        srv::SetParameters_Response_ r;
        q.parameters({param("node.episodes", INTEGER, 0, 5), param("node.real_time_factor", DOUBLE, -1.0),
                      param("node.real_time_factor", INTEGER, 0, 2), param("no.such", DOUBLE, 1.0)});
        const bool ok = set.call(q, r, deadline, 1.0);
        out << ",\"refused\":" << (ok ? list(r.results(), result) : "null");
    }
    {
        srv::SetParametersAtomically_Request_ q;
        srv::SetParametersAtomically_Response_ r;
        q.parameters({param("node.real_time_factor", DOUBLE, 0.0), param("seed", INTEGER, 0, 3)});
        const bool ok = atomic.call(q, r, deadline, 1.0);
        out << ",\"atomic_refused\":" << (ok ? result(r.result()) : "null");
        // Accepted: the simulator runs as fast as it can from now on.
        q.parameters({param("node.real_time_factor", DOUBLE, 0.0)});
        const bool ok2 = atomic.call(q, r, deadline);
        out << ",\"accepted\":" << (ok2 ? result(r.result()) : "null");
    }
    std::string changes;
    while (now_s() < deadline && changes.empty()) {
        msg::ParameterEvent_ e;
        SampleInfo info;
        while (events->take_next_sample(&e, &info) == ReturnCode_t::RETCODE_OK) {
            if (!info.valid_data) continue;
            changes += std::string(changes.empty() ? "" : ",") + "{\"node\":" + json_string(e.node()) + ",\"changed\":" +
                       list(e.changed_parameters(),
                            [](const msg::Parameter_ &p) { return "[" + json_string(p.name()) + "," + plain(p.value()) + "]"; }) +
                       "}";
        }
        sleep_ms(10);
    }
    out << ",\"events\":[" << changes << "]}";
    return finish(dp, out);
}
